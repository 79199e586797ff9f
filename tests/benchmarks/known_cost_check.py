"""The tuning BO with its cost objective known against the same BO that models it (#26 item 1).

    .venv/bin/python tests/benchmarks/known_cost_check.py TABLE_JSON [--seeds 10]
        [--max-evals 60] [--thresholds 0.56,...]

TABLE_JSON is an exhaustive table of ``enead.tuning.study.build_table`` (every configuration
of the knob space on every level: FLOPs/s, vehicle NDS), saved as JSON. Per level and seed,
``bo`` is replayed from scratch twice against it, once with the cost column modelled by a
forest (the paper's form, the sweeper's default) and once with it given as known
(``Instance.known_cost``: used exactly, EHVI integrates over the NDS alone), and random
search beside them. Printed per method: the median evaluations until the dictionary equals
the exhaustive one (a run that never gets there within the budget counts as budget + 1) and
how many runs got there; then known minus modelled and known minus random, paired by
(level, seed), each with its 95 % bootstrap interval of the mean and its verdict. Every
number is emulated.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from enead.tuning.study import replay
from enead.tuning.study_measures import evaluations_to_oracle, exhaustive_answers
from enead.tuning.surrogate import DiscreteSpace
from enead.utils.stats import mean_ci95

VARIANTS = {"bo, cost modelled": ("bo", False), "bo, cost known": ("bo", True)}
VARIANTS["random"] = ("random", False)


def reach(table: dict, seeds: int, budget: int, thresholds: list[float]) -> dict[str, dict]:
    """Evaluations to the exhaustive dictionary, per variant, keyed by (level, seed); a run
    that does not get there within ``budget`` (at most the space's size) counts budget + 1."""
    space = DiscreteSpace.of(table["knobs"])
    out: dict[str, dict] = {name: {} for name in VARIANTS}
    for level, rows in table["levels"].items():
        values = np.array(rows)
        oracle = exhaustive_answers(values, thresholds)
        for seed in range(seeds):
            for name, (method, known) in VARIANTS.items():
                tuner = replay(method, space, values, seed, budget, known_cost=known)
                n = evaluations_to_oracle(tuner, oracle, thresholds)
                out[name][(int(level), seed)] = budget + 1 if n is None else n
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("table", help="a build_table() JSON")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--max-evals", type=int, default=60)
    parser.add_argument("--thresholds", default=None, help="comma-separated vehicle NDS")
    args = parser.parse_args()
    with open(args.table) as stream:
        table = json.load(stream)
    thresholds = (
        [float(t) for t in args.thresholds.split(",")]
        if args.thresholds
        else [float(t) for t in table["thresholds"]]
    )
    budget = min(args.max_evals, len(DiscreteSpace.of(table["knobs"]).configurations()))
    results = reach(table, args.seeds, budget, thresholds)
    print(f"requirements {thresholds}; {len(table['levels'])} levels x {args.seeds} seeds")
    print(f"budget {budget} evaluations")
    for name, runs in results.items():
        counts = np.array(list(runs.values()))
        reached = f"{int((counts <= budget).sum())}/{len(counts)} reached"
        print(f"{name:20s} median {np.median(counts):5.1f} evaluations ({reached})")
    for other in ("bo, cost modelled", "random"):
        print(paired("bo, cost known", other, results))


def paired(name: str, other: str, results: dict[str, dict]) -> str:
    """``name`` minus ``other``, paired by (level, seed): the mean, its 95 % interval and
    what it says."""
    keys = sorted(results[name])
    difference = [results[name][k] - results[other][k] for k in keys]
    interval = mean_ci95(difference, random_state=0, method="BCa", resamples=10_000)
    if interval is None or interval[0] <= 0.0 <= interval[1]:
        verdict = "not distinguishable"
    else:
        verdict = "fewer" if interval[1] < 0 else "more"
    shown = "none" if interval is None else f"[{interval[0]:+.1f}, {interval[1]:+.1f}]"
    return (
        f"{name} minus {other}: mean {float(np.mean(difference)):+.1f} evaluations, "
        f"95 % CI {shown}: {verdict}"
    )


if __name__ == "__main__":
    main()
