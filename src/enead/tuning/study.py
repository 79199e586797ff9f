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
from enead.tuning.surrogate import DiscreteSpace

log = logging.getLogger(__name__)
OBJECTIVES = {"flops_per_s": "minimize", "vehicle_nds": "maximize"}
VARIANT_NAMES = {
    "scratch": "from scratch",
    "meta": "meta prior (the paper's mean of the earlier levels)",
    "rank": "meta prior, rank-weighted (meta_weighting: rank)",
}


def build_table(overrides: list[str], workers: int) -> dict[str, Any]:
    """Every configuration on every level: {space, levels: {level: [[flops_per_s, nds]...]}}."""
    from enead.config import compose_groups
    from enead.config.validate import validate_node
    from enead.perception.configuration import Configuration, ConfigurationEvaluator
    from enead.perception.difficulty import scenario_levels
    from enead.tuning.experiment import Settings
    from enead.utils.run import write_json_atomic
    from enead.world.dataset import build_dataset

    cfg, groups = compose_groups(
        "world",
        "energy",
        "perception",
        "device",
        "knobs",
        "accuracy",
        overrides=["+experiment=tune", *overrides],
    )
    settings = validate_node(cfg.tune, Settings, "tune")
    cache_dir = Path(cfg.paths.cache_dir)
    dataset, _ = build_dataset(
        groups["world"], settings.dataset, cfg.seed, groups["energy"], cache_dir, workers=workers
    )
    records = list(dataset)
    levels = scenario_levels(
        records,
        groups["perception"],
        settings.labeller,
        settings.levels,
        cache_dir,
        cfg.seed,
        groups["world"].step_s,
    )
    knobs = dict(groups["knobs"].knobs)
    space = DiscreteSpace.of(knobs)
    configurations = space.configurations()
    key = hashlib.sha256(
        json.dumps([[r.sha256 for r in records], levels, knobs, cfg.seed, overrides]).encode()
    ).hexdigest()[:16]
    path = cache_dir / "tuning_tables" / f"{key}.json"
    if path.is_file():
        return json.loads(path.read_text())
    table: dict[str, Any] = {"knobs": knobs, "levels": {}}
    for level in range(1, settings.levels + 1):
        chosen = [
            r
            for r, lv in zip(records, levels, strict=True)
            if lv == level and r.spec.split == settings.split
        ]
        evaluator = ConfigurationEvaluator(
            groups["perception"],
            groups["device"],
            chosen,
            cache_dir,
            cfg.seed,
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


def _anchors(values: np.ndarray) -> tuple[int, int]:
    return int(np.argmin(values[:, 0])), int(np.argmax(values[:, 0]))


def replay(
    method: str,
    space: DiscreteSpace,
    values: np.ndarray,
    seed: int,
    budget: int,
    prior: np.ndarray | None = None,
    sources: list[np.ndarray] | None = None,
) -> Instance:
    """One instance tuned against the table by ``method`` for ``budget`` evaluations (with
    the meta prior ``prior``, or the rank-weighted ``sources``)."""
    tuner = Instance(
        space, OBJECTIVES, _anchors(values), seed=seed, prior=prior, sources=sources or None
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


def normalised_cc(tuner: Instance, values: np.ndarray, thresholds: list[float], upto: int) -> float:
    """Mean over thresholds of the normalised cost of the dictionary's answer after ``upto``
    evaluations."""
    history = tuner.history
    tuner.history = history[:upto]
    try:
        answers = tuner.dictionary(thresholds)
    finally:
        tuner.history = history
    low, high = values[tuner.anchors[0], 0], values[tuner.anchors[1], 0]
    return float(np.mean([(values[i, 0] - low) / (high - low) for i in answers.values()]))


def evaluations_to_oracle(
    tuner: Instance, oracle: dict[float, int], thresholds: list[float]
) -> int | None:
    history = tuner.history
    try:
        for n in range(2, len(history) + 1):
            tuner.history = history[:n]
            if tuner.dictionary(thresholds) == oracle:
                return n
    finally:
        tuner.history = history
    return None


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
        "--thresholds",
        type=_thresholds,
        default=None,
        help="accuracy requirements (vehicle NDS), comma-separated, each in (0, 1); default: "
        "A1..A8 of conf/accuracy (levels 3-4 meet none of them: give lower ones to see the "
        "transfer where the hard levels have a non-trivial dictionary)",
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    # CI sizes: 8 short clips, 2 levels, linear filling only (no trained predictor needed)
    smoke = [
        "tune.dataset.count=8",
        "tune.dataset.duration_s=4.0",
        "tune.levels=2",
        "knobs.knobs.interpolation=[linear]",
        "knobs.knobs.skip=[0,1,2,3]",
    ]
    overrides = smoke if args.smoke else []
    table = build_table(overrides, args.workers)
    space = DiscreteSpace.of(table["knobs"])
    thresholds = args.thresholds or [float(t) for t in table["thresholds"]]
    levels = {int(k): np.array(v) for k, v in table["levels"].items()}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    budget = min(args.max_evals, len(space.configurations()))
    methods = ["heuristic", "rl", "bo", "random"]
    curves = {m: [] for m in methods}
    reach: dict[str, list] = {m: [] for m in methods}
    variants = ("scratch", "meta", "rank")  # bo from scratch, the paper's mean prior, rank
    transfer: dict[str, list] = {v: [] for v in variants}  # level 2's curves
    reach_meta: dict[tuple[int, str], list] = {}
    for seed in range(args.seeds):
        per_level = {m: [] for m in methods}
        scratch: dict[int, Instance] = {}  # bo from scratch per level: the transfer reuses it
        oracles: dict[int, dict[float, int]] = {}
        for level, values in levels.items():
            full = replay("random", space, values, seed, len(values))
            oracle = oracles[level] = full.dictionary(thresholds)
            for method in methods:
                tuner = replay(method, space, values, seed, budget)
                if method == "bo":
                    scratch[level] = tuner
                per_level[method].append(
                    [normalised_cc(tuner, values, thresholds, n) for n in range(2, budget + 1)]
                )
                reach[method].append(evaluations_to_oracle(tuner, oracle, thresholds))
        for method in methods:  # one curve per seed: the mean over the levels
            curves[method].append(np.mean(per_level[method], axis=0).tolist())
        # Transfer, as the sweeper tunes the instances: level by level, each meta variant
        # carrying the estimates of its own earlier levels (level 1 has none: bo from scratch).
        first = scratch[min(levels)].function_estimate()
        carried = {"meta": [first], "rank": [first]}
        for level in sorted(levels)[1:]:
            values, oracle = levels[level], oracles[level]
            tuners = {
                "scratch": scratch[level],
                "meta": replay(
                    "bo", space, values, seed, budget, prior=meta_prior(carried["meta"])
                ),
                "rank": replay("bo", space, values, seed, budget, sources=list(carried["rank"])),
            }
            for name, tuner in tuners.items():
                reach_meta.setdefault((level, name), []).append(
                    evaluations_to_oracle(tuner, oracle, thresholds)
                )
                if level == 2:
                    transfer[name].append(
                        [normalised_cc(tuner, values, thresholds, n) for n in range(2, budget + 1)]
                    )
            for name in carried:
                carried[name].append(tuners[name].function_estimate())
        log.info("seed %d done", seed)
    _write(out, curves, reach, transfer, reach_meta, budget, levels, space, thresholds)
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


def _write(out, curves, reach, transfer, reach_meta, budget, levels, space, thresholds) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    iterations = list(range(2, budget + 1))
    for name, data, file in (
        ("tuning", curves, "tuning_curves"),
        ("transfer", transfer, "transfer"),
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
            axis.plot(iterations, mean, label="bo (w/o meta)" if m == "bo" else m)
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
    lines = [
        "# Tuning study (emulated)",
        "",
        "Requirements (vehicle NDS): " + ", ".join(f"{t:g}" for t in thresholds),
        "",
        "| method | median evaluations to the exhaustive dictionary |",
        "|---|---|",
    ]
    lines += [f"| {m}, every level | {_median(v, budget)} |" for m, v in reach.items()]
    lines += [
        f"| bo, level {level}, {VARIANT_NAMES[name]} | {_median(v, budget)} |"
        for (level, name), v in sorted(reach_meta.items())
    ]
    lines += [
        "",
        f"Exhaustive configuration per level at {a6}:",
        "",
        "| level | configuration |",
        "|---|---|",
    ]
    for level, values in levels.items():
        full = replay("random", space, values, 0, len(values))
        lines.append(f"| {level} | {configurations[full.dictionary([a6])[a6]]} |")
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    raise SystemExit(main())
