"""The paper's tuning figures, driving the engine in-process on one exhaustive table.

``python -m enead.tuning.study [--seeds 10] [--max-evals 60] [--smoke]`` evaluates every
configuration of the knob space on every level once (cached; the same evaluation as
``+experiment=tune``), then replays the tuning methods against that table, so each "evaluation"
is a table look-up and many seeds are cheap:

- tuning curves: heuristic, rl and bo without meta from scratch; per iteration the normalised
  computation of the incumbent configurations (the dictionary's answers, cost min-max
  normalised with the instance's anchors) averaged over the accuracy requirements, mean and
  spread over seeds of the mean over levels (the paper's "Normalized C-C");
- transfer: every level after the first tuned with the meta prior of the levels before it
  (the paper's mean, and rank-weighted) against the same level from scratch; the transfer
  curve is level 2's;
- evaluations until each method's dictionary equals the exhaustive one (median over seeds);
- the table of configurations per level at the default requirement (A6 = 0.74).

Writes CSVs, PNGs and a markdown summary into ``--out`` (default outputs/tuning_study/).
Every figure is emulated.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from enead.tuning.baselines import PROPOSERS
from enead.tuning.engine import Instance, meta_prior
from enead.tuning.study_measures import (
    OBJECTIVES,
    anchors,
    curve_reach,
    draw_noise,
    evaluations_to_oracle,
    evaluations_to_tolerance,
    exhaustive_answers,
    exhaustive_cc,
    normalised_cc,
)
from enead.tuning.surrogate import DiscreteSpace

log = logging.getLogger(__name__)
VARIANT_NAMES = {
    "scratch": "from scratch",
    "meta": "meta prior (the paper's mean of the earlier levels)",
    "meta_own_data": "meta prior, spread at least the own data's (meta_uncertainty: own_data)",
    "rank": "meta prior, rank-weighted (meta_weighting: rank)",
}


def build_table(overrides: list[str], workers: int, redraw: int = 0) -> dict[str, Any]:
    """Every configuration on every level: {space, levels: {level: [[flops_per_s, nds]...]}}.

    ``redraw`` > 0 seeds the detector emulators' random draws with the run's seed + redraw
    (the scenarios and their levels stay the run's): the same evaluation drawn anew, which
    measures how much of a configuration's NDS is the draw."""
    from enead.config import compose_groups
    from enead.config.validate import validate_node
    from enead.perception.configuration import Configuration, ConfigurationEvaluator
    from enead.perception.levels import levels_for
    from enead.tuning.experiment import Settings, level_scenarios
    from enead.utils.run import write_json_atomic
    from enead.world.dataset import build_dataset

    cfg, groups = compose_groups(
        "world",
        "energy",
        "perception",
        "device",
        "knobs",
        "accuracy",
        "levels",
        overrides=["+experiment=tune", *overrides],
    )
    settings = validate_node(cfg.tune, Settings, "tune")
    cache_dir = Path(cfg.paths.cache_dir)
    dataset, _ = build_dataset(
        groups["world"], settings.dataset, cfg.seed, groups["energy"], cache_dir, workers=workers
    )
    records = list(dataset)
    levels = levels_for(
        records,
        groups["perception"],
        groups["levels"],
        cfg.seed,
        groups["world"].step_s,
        cache_dir,
        "the tuning study",
    )
    knobs = dict(groups["knobs"].knobs)
    space = DiscreteSpace.of(knobs)
    configurations = space.configurations()
    draws = cfg.seed + redraw
    identity = [[r.sha256 for r in records], levels.data["kind_levels"], knobs, cfg.seed, overrides]
    if redraw:  # the run's own draws keep the key they always had
        identity.append({"redraw": redraw})
    key = hashlib.sha256(json.dumps(identity).encode()).hexdigest()[:16]
    path = cache_dir / "tuning_tables" / f"{key}.json"
    if path.is_file():
        return json.loads(path.read_text())
    table: dict[str, Any] = {"knobs": knobs, "levels": {}}
    for level in range(1, levels.count + 1):
        chosen = level_scenarios(records, levels, level, settings.split)
        evaluator = ConfigurationEvaluator(
            groups["perception"],
            groups["device"],
            chosen,
            cache_dir,
            draws,
            groups["world"].step_s,
        )
        start = time.perf_counter()
        results = evaluator.evaluate_many(
            [Configuration.from_knobs(c, groups["perception"]) for c in configurations], workers
        )
        log.info(
            "level %d: %d configurations in %.0f s",
            level,
            len(results),
            time.perf_counter() - start,
        )
        table["levels"][str(level)] = [[r.flops_per_s, r.vehicle_nds] for r in results]
    table["thresholds"] = list(groups["accuracy"].thresholds.values())
    write_json_atomic(path, table)
    return table


def replay(
    method: str,
    space: DiscreteSpace,
    values: np.ndarray,
    seed: int,
    budget: int,
    prior: np.ndarray | None = None,
    sources: list[np.ndarray] | None = None,
    meta_uncertainty: str = "residual",
    known_cost: bool = False,
) -> Instance:
    """One instance tuned against the table by ``method`` for ``budget`` evaluations (with
    the meta prior ``prior``, or the rank-weighted ``sources``); ``known_cost``: the table's
    cost column given to the instance as known (Instance.known_cost), not modelled."""
    tuner = Instance(
        space,
        OBJECTIVES,
        anchors(values),
        seed=seed,
        prior=prior,
        sources=sources or None,
        meta_uncertainty=meta_uncertainty,
        known_cost=values[:, 0] if known_cost else None,
    )
    rng = np.random.default_rng(seed)
    order = [int(i) for i in rng.permutation(len(values))]
    while len(tuner.done) < min(budget, len(values)):
        if len(tuner.done) < 2:
            pick = tuner.anchors[len(tuner.done)]
        elif method == "bo":
            pick = tuner.ask(1)[0]
        elif method in PROPOSERS:
            pick = PROPOSERS[method](tuner)
        else:  # random
            pick = next(i for i in order if i not in tuner.done)
        tuner.tell(pick, {"flops_per_s": values[pick, 0], "vehicle_nds": values[pick, 1]})
    return tuner


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m enead.tuning.study",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--max-evals", type=int, default=60)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="outputs/tuning_study")
    parser.add_argument("--smoke", action="store_true", help="CI sizes (+smoke=ci)")
    parser.add_argument(
        "--levels",
        default=None,
        help="a levels.json (+experiment=scenarios; make reproduce passes its own); default: "
        "the levels cut from the tuning dataset",
    )
    parser.add_argument(
        "--thresholds",
        type=_thresholds,
        default=None,
        help="accuracy requirements (vehicle NDS), comma-separated, each in (0, 1); default: "
        "A1..A8 of conf/accuracy (levels 3-4 meet none of them: give lower ones to see the "
        "transfer where the hard levels have a non-trivial dictionary)",
    )
    parser.add_argument(
        "--redraws",
        type=int,
        default=2,
        help="tables drawn again with other detector seeds (default 2) to measure how much "
        "of each NDS is the draw; the reach within that noise is reported beside the exact",
    )
    args = parser.parse_args(argv)
    if args.redraws < 0:
        parser.error(f"--redraws {args.redraws}: give 0 or more")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    # CI sizes: 8 short clips, 2 levels, linear filling only (no trained predictor needed)
    smoke = [
        "tune.dataset.count=8",
        "tune.dataset.duration_s=4.0",
        "levels.count=2",
        "levels.draws=2",
        "levels.workers=1",
        "knobs.knobs.interpolation=[linear]",
        "knobs.knobs.skip=[0,1,2,3]",
    ]
    overrides = smoke if args.smoke else []
    if args.levels:
        overrides = [*overrides, f"levels.file={args.levels}"]
    table = build_table(overrides, args.workers)
    redrawn = [build_table(overrides, args.workers, redraw=k) for k in range(1, args.redraws + 1)]
    space = DiscreteSpace.of(table["knobs"])
    thresholds = args.thresholds or [float(t) for t in table["thresholds"]]
    levels = {int(k): np.array(v) for k, v in table["levels"].items()}
    noise = draw_noise([table, *redrawn], thresholds) if redrawn else {}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    budget = min(args.max_evals, len(space.configurations()))
    methods = ["heuristic", "rl", "bo", "random"]
    curves = {m: [] for m in methods}
    reach: dict[str, list] = {m: [] for m in methods}
    # the same, within the draw noise (evaluations_to_tolerance, the level's median std)
    reach_tolerant: dict[str, list] = {m: [] for m in methods}
    # bo from scratch, the paper's mean prior (with either spread), rank-weighted
    variants = ("scratch", "meta", "meta_own_data", "rank")
    transfer: dict[str, list] = {v: [] for v in variants}  # level 2's curves
    reach_meta: dict[tuple[int, str], list] = {}
    reach_meta_tolerant: dict[tuple[int, str], list] = {}

    def count_within_noise(tuner: Instance, level: int) -> int | None:
        values = levels[level]
        return evaluations_to_tolerance(tuner, values, thresholds, noise[level]["median_std"])

    oracles = {level: exhaustive_answers(values, thresholds) for level, values in levels.items()}
    for seed in range(args.seeds):
        per_level = {m: [] for m in methods}
        scratch: dict[int, Instance] = {}  # bo from scratch per level: the transfer reuses it
        for level, values in levels.items():
            oracle = oracles[level]
            for method in methods:
                tuner = replay(method, space, values, seed, budget)
                if method == "bo":
                    scratch[level] = tuner
                per_level[method].append(
                    [normalised_cc(tuner, values, thresholds, n) for n in range(2, budget + 1)]
                )
                reach[method].append(evaluations_to_oracle(tuner, oracle, thresholds))
                if noise:  # only measured with redraws
                    reach_tolerant[method].append(count_within_noise(tuner, level))
        for method in methods:  # one curve per seed: the mean over the levels
            curves[method].append(np.mean(per_level[method], axis=0).tolist())
        # Transfer, as the sweeper tunes the instances: level by level, each meta variant
        # carrying the estimates of its own earlier levels (level 1 has none: bo from scratch).
        first = scratch[min(levels)].function_estimate()
        carried = {"meta": [first], "meta_own_data": [first], "rank": [first]}
        for level in sorted(levels)[1:]:
            values, oracle = levels[level], oracles[level]
            tuners = {
                "scratch": scratch[level],
                "meta": replay(
                    "bo", space, values, seed, budget, prior=meta_prior(carried["meta"])
                ),
                "meta_own_data": replay(
                    "bo",
                    space,
                    values,
                    seed,
                    budget,
                    prior=meta_prior(carried["meta_own_data"]),
                    meta_uncertainty="own_data",
                ),
                "rank": replay("bo", space, values, seed, budget, sources=list(carried["rank"])),
            }
            for name, tuner in tuners.items():
                reach_meta.setdefault((level, name), []).append(
                    evaluations_to_oracle(tuner, oracle, thresholds)
                )
                if noise:
                    reach_meta_tolerant.setdefault((level, name), []).append(
                        count_within_noise(tuner, level)
                    )
                if level == 2:
                    transfer[name].append(
                        [normalised_cc(tuner, values, thresholds, n) for n in range(2, budget + 1)]
                    )
            for name in carried:
                carried[name].append(tuners[name].function_estimate())
        log.info("seed %d done", seed)
    reaches = {"exact": (reach, reach_meta), "tolerant": (reach_tolerant, reach_meta_tolerant)}
    _write(out, curves, reaches, transfer, noise, budget, levels, space, thresholds)
    return 0


def _thresholds(text: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give numbers separated by commas, for example 0.60,0.62,0.64"
        ) from None
    bad = [v for v in values if not 0.0 < v < 1.0]
    if not values or bad:
        raise argparse.ArgumentTypeError(
            f"{text!r}: every requirement is a vehicle NDS in (0, 1)"
            + (f"; not {bad}" if bad else "")
        )
    return sorted(set(values))


def _median(values: list, budget: int) -> str:
    """Median evaluations, a run that never got there counting as more than the budget."""
    reached = [v for v in values if v is not None]
    median = float(np.median([v if v is not None else np.inf for v in values]))
    shown = f"{median:g}" if np.isfinite(median) else f"> {budget}"
    return f"{shown} (reached in {len(reached)} of {len(values)} runs)"


def _write(out, curves, reaches, transfer, noise, budget, levels, space, thresholds) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    iterations = list(range(2, budget + 1))
    labels = {"bo": "bo (w/o meta)", "scratch": "bo from scratch", "meta": "meta prior (mean)"}
    labels |= {"meta_own_data": "meta prior, own-data spread", "rank": "meta prior, rank-weighted"}
    for name, data, file in (
        ("tuning curves, every level", curves, "tuning_curves"),
        ("transfer to level 2", transfer, "transfer"),
    ):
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
            axis.plot(iterations, mean, label=labels.get(m, m))
            axis.fill_between(iterations, mean - std, mean + std, alpha=0.2)
        axis.set_xlabel("evaluations")
        axis.set_ylabel("normalised C-C (mean over requirements)")
        axis.set_title(f"{name} (emulated): mean and spread over seeds")
        axis.legend()
        figure.tight_layout()
        figure.savefig(out / f"{file}.png", dpi=110)
        plt.close(figure)
    configurations = space.configurations()
    a6 = min(thresholds, key=lambda t: abs(t - 0.74))
    (reach, reach_meta), (tolerant, tolerant_meta) = reaches["exact"], reaches["tolerant"]
    lines = [
        "# Tuning study (emulated)",
        "",
        "Requirements (vehicle NDS): " + ", ".join(f"{t:g}" for t in thresholds),
        "",
    ]
    if noise:
        lines += [
            "How much is the draw: every configuration evaluated again with the detector "
            "emulators seeded anew (the same scenarios): the standard deviation of its NDS "
            "over the draws, and the share of the exhaustive dictionary's answers that "
            "another draw gives too.",
            "",
            "| level | NDS std over draws, median (max) | exhaustive answers kept |",
            "|---|---|---|",
        ]
        lines += [
            f"| {level} | {n['median_std']:.4f} ({n['max_std']:.4f}) | {n['answers_kept']:.0%} |"
            for level, n in sorted(noise.items())
        ]
        lines += [
            "",
            "Within the noise: evaluations until every answer costs no more than the "
            "exhaustive answer for the requirement raised by the level's median std.",
            "",
        ]
    header = "| method | median evaluations to the exhaustive dictionary |"
    rule = "|---|---|"
    if noise:
        header, rule = header + " within the noise |", rule + "---|"
    lines += [header, rule]

    def row(label, exact, within):
        cells = f"| {label} | {_median(exact, budget)} |"
        return cells + (f" {_median(within, budget)} |" if noise else "")

    lines += [row(f"{m}, every level", v, tolerant[m]) for m, v in reach.items()]
    lines += [
        row(f"bo, level {level}, {VARIANT_NAMES[name]}", v, tolerant_meta.get((level, name)))
        for (level, name), v in sorted(reach_meta.items())
    ]
    if 2 in levels and any(transfer.values()):
        floor = exhaustive_cc(levels[2], thresholds)
        reached = {
            VARIANT_NAMES[name]: curve_reach(data, floor) for name, data in transfer.items() if data
        }
        lines += [
            "",
            "The transfer curve (transfer.png, level 2), read as the paper reads its figure: "
            "evaluations until the mean normalised C-C over seeds is within 5 % of the "
            f"exhaustive dictionary's ({floor:.3f}): "
            + "; ".join(
                f"{name} {n if n is not None else f'> {budget}'}" for name, n in reached.items()
            )
            + ".",
        ]
    lines += [
        "",
        f"Exhaustive configuration per level at {a6}:",
        "",
        "| level | configuration |",
        "|---|---|",
    ]
    for level, values in levels.items():
        lines.append(f"| {level} | {configurations[exhaustive_answers(values, [a6])[a6]]} |")
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    raise SystemExit(main())
