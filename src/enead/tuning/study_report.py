"""The tuning study's outputs: the curves' CSVs and figures, and summary.md.

enead.tuning.study replays the methods; this module writes what they measured: per figure
(the tuning curves over every level, the transfer to level 2) a CSV of the mean and spread
over seeds per iteration and a PNG, and a markdown summary (the draw noise, the median
evaluations until each method's dictionary equals the exhaustive one, the transfer curve read
as the paper reads it, the exhaustive configuration per level). Every figure is emulated.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from enead.tuning.study_measures import curve_reach, exhaustive_answers, exhaustive_cc
from enead.utils.stats import mean_ci95

VARIANT_NAMES = {
    "scratch": "from scratch",
    "meta": "meta prior (the paper's mean of the earlier levels)",
    "meta_own_data": "meta prior, spread at least the own data's (meta_uncertainty: own_data)",
    "rank": "meta prior, rank-weighted (meta_weighting: rank)",
    "requirements": "requirement-aware acquisition, from scratch",
    "requirements_meta": "requirement-aware acquisition, meta prior (mean)",
}
CURVE_LABELS = {
    "bo": "bo (w/o meta)",
    "scratch": "bo from scratch",
    "meta": "meta prior (mean)",
    "meta_own_data": "meta prior, own-data spread",
    "rank": "meta prior, rank-weighted",
    "bo_requirements": "bo, requirement-aware (w/o meta)",
    "requirements": "requirement-aware from scratch",
    "requirements_meta": "requirement-aware, meta prior (mean)",
}
# Paired comparisons of the evaluations to the exhaustive dictionary (first minus second):
# from scratch on every level, and the transfer on each level after the first.
SCRATCH_PAIRS = (("bo_requirements", "bo"), ("bo_requirements", "random"), ("bo", "random"))
TRANSFER_PAIRS = (
    ("meta", "scratch"),
    ("requirements_meta", "requirements"),
    ("requirements_meta", "meta"),
)


def write_study(
    out, curves, reaches, transfer, noise, budget, levels, space, thresholds, provenance=""
) -> None:
    """The CSVs, PNGs and summary.md of one study into ``out`` (the summary also printed);
    ``provenance``: the command and date that made it, written under the title."""
    iterations = list(range(2, budget + 1))
    for name, data, file in (
        ("tuning curves, every level", curves, "tuning_curves"),
        ("transfer to level 2", transfer, "transfer"),
    ):
        _curve_files(Path(out), name, data, file, iterations)
    lines = [
        "# Tuning study (emulated)",
        "",
        *([provenance, ""] if provenance else []),
        "Requirements (vehicle NDS): " + ", ".join(f"{t:g}" for t in thresholds),
        "",
    ]
    lines += _noise_lines(noise)
    lines += _reach_lines(reaches, noise, budget)
    lines += _comparison_lines(*reaches["exact"], budget)
    lines += _transfer_lines(transfer, levels, thresholds, budget)
    lines += _exhaustive_lines(levels, space, thresholds)
    (Path(out) / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def _curve_files(out: Path, name: str, data: dict, file: str, iterations: list[int]) -> None:
    """``file``.csv (mean and std over seeds per iteration and method) and ``file``.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(out / f"{file}.csv", "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["iteration", *[f"{m}_{s}" for m in data for s in ("mean", "std")]])
        arrays = {m: np.array(v) for m, v in data.items() if v}
        for j, n in enumerate(iterations):
            writer.writerow(
                [n, *[f"{f(arrays[m][:, j]):.5f}" for m in arrays for f in (np.mean, np.std)]]
            )
    figure, axis = plt.subplots(figsize=(6, 4))
    for m, array in ((m, np.array(v)) for m, v in data.items() if v):
        mean, std = array.mean(axis=0), array.std(axis=0)
        axis.plot(iterations, mean, label=CURVE_LABELS.get(m, m))
        axis.fill_between(iterations, mean - std, mean + std, alpha=0.2)
    axis.set_xlabel("evaluations")
    axis.set_ylabel("normalised C-C (mean over requirements)")
    axis.set_title(f"{name} (emulated): mean and spread over seeds")
    axis.legend()
    figure.tight_layout()
    figure.savefig(out / f"{file}.png", dpi=110)
    plt.close(figure)


def _noise_lines(noise: dict[int, dict]) -> list[str]:
    if not noise:
        return []
    lines = [
        "How much is the draw: every configuration evaluated again with the detector "
        "emulators seeded anew (the same scenarios): the standard deviation of its NDS "
        "over the draws, and the share of the exhaustive dictionary's answers that "
        "another draw gives too.",
        "",
        "| level | NDS std over draws, median (max) | exhaustive answers kept "
        "| each evaluation's standard error, median (max) |",
        "|---|---|---|---|",
    ]
    lines += [
        f"| {level} | {n['median_std']:.4f} ({n['max_std']:.4f}) | {n['answers_kept']:.0%} | "
        + (f"{n['median_sem']:.4f} ({n['max_sem']:.4f})" if "median_sem" in n else "one draw")
        + " |"
        for level, n in sorted(noise.items())
    ]
    if any("median_sem" in n for n in noise.values()):
        lines += [
            "",
            "Each evaluation is the mean over several emulator draws (the command's --draws); "
            "its standard error is the std over those draws / sqrt(draws). The std over "
            "draws then compares whole averaged tables.",
        ]
    return lines + [
        "",
        "Within the noise: evaluations until every answer costs no more than the "
        "exhaustive answer for the requirement raised by the level's median std.",
        "",
    ]


def _reach_lines(reaches: dict, noise: dict, budget: int) -> list[str]:
    """The table of median evaluations to the exhaustive dictionary, per method and variant."""
    (reach, reach_meta), (tolerant, tolerant_meta) = reaches["exact"], reaches["tolerant"]
    header = "| method | median evaluations to the exhaustive dictionary |"
    rule = "|---|---|"
    if noise:
        header, rule = header + " within the noise |", rule + "---|"

    def row(label, exact, within):
        cells = f"| {label} | {median_evaluations(exact, budget)} |"
        return cells + (f" {median_evaluations(within, budget)} |" if noise else "")

    lines = [header, rule]
    lines += [row(f"{m}, every level", v, tolerant[m]) for m, v in reach.items()]
    return lines + [
        row(f"bo, level {level}, {VARIANT_NAMES[name]}", v, tolerant_meta.get((level, name)))
        for (level, name), v in sorted(reach_meta.items())
    ]


def _comparison_lines(reach: dict, reach_meta: dict, budget: int) -> list[str]:
    """Paired differences of the evaluations to the exhaustive dictionary (a run that never
    got there counts budget + 1), by level and seed, with their 95 % BCa intervals."""
    by_level: dict[int, dict[str, list]] = {}
    for (level, name), values in sorted(reach_meta.items()):
        by_level.setdefault(level, {})[name] = values
    rows = [("from scratch, every level", a, b, reach) for a, b in SCRATCH_PAIRS]
    rows += [
        (f"level {level}", a, b, runs)
        for level, runs in sorted(by_level.items())
        for a, b in TRANSFER_PAIRS
    ]
    lines = [
        "",
        "Paired by level and seed (a run that never reaches the exhaustive dictionary counts "
        f"{budget + 1}): the mean difference in evaluations, first minus second, with its "
        "95 % BCa bootstrap interval.",
        "",
        "| runs | first | second | pairs | mean difference | 95 % interval | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, first, second, data in rows:
        if not data.get(first) or not data.get(second):
            continue
        pairs = _counted(data[first], budget) - _counted(data[second], budget)
        interval = mean_ci95(pairs, random_state=0, method="BCa", resamples=10_000)
        verdict = "not distinguishable"
        if interval is not None and not interval[0] <= 0.0 <= interval[1]:
            verdict = "fewer" if interval[1] < 0 else "more"
        shown = "-" if interval is None else f"[{interval[0]:+.1f}, {interval[1]:+.1f}]"
        lines.append(
            f"| {label} | {CURVE_LABELS.get(first, first)} | {CURVE_LABELS.get(second, second)} "
            f"| {len(pairs)} | {pairs.mean():+.1f} | {shown} | {verdict} |"
        )
    return lines


def _counted(values: list, budget: int) -> np.ndarray:
    return np.array([budget + 1 if v is None else v for v in values], dtype=float)


def _transfer_lines(transfer: dict, levels: dict, thresholds: list[float], budget: int):
    """The transfer curve read as the paper reads its figure (level 2)."""
    if 2 not in levels or not any(transfer.values()):
        return []
    floor = exhaustive_cc(levels[2], thresholds)
    reached = {
        VARIANT_NAMES[name]: curve_reach(data, floor) for name, data in transfer.items() if data
    }
    return [
        "",
        "The transfer curve (transfer.png, level 2), read as the paper reads its figure: "
        "evaluations until the mean normalised C-C over seeds is within 5 % of the "
        f"exhaustive dictionary's ({floor:.3f}): "
        + "; ".join(
            f"{name} {n if n is not None else f'> {budget}'}" for name, n in reached.items()
        )
        + ".",
    ]


def _exhaustive_lines(levels: dict, space, thresholds: list[float]) -> list[str]:
    """The exhaustive configuration per level at the default requirement (A6 = 0.74)."""
    configurations = space.configurations()
    a6 = min(thresholds, key=lambda t: abs(t - 0.74))
    lines = ["", f"Exhaustive configuration per level at {a6}:", "", "| level | configuration |"]
    lines.append("|---|---|")
    for level, values in levels.items():
        lines.append(f"| {level} | {configurations[exhaustive_answers(values, [a6])[a6]]} |")
    return lines


def median_evaluations(values: list, budget: int) -> str:
    """Median evaluations, a run that never got there counting as more than the budget."""
    reached = [v for v in values if v is not None]
    median = float(np.median([v if v is not None else np.inf for v in values]))
    shown = f"{median:g}" if np.isfinite(median) else f"> {budget}"
    return f"{shown} (reached in {len(reached)} of {len(values)} runs)"
