"""What the MC-dropout threshold G does to the classifier in the loop, read off recorded drives.

    .venv/bin/python tests/benchmarks/in_loop_threshold.py METRICS_JSON... [--vote-window 5]
        [--thresholds 0.02 0.03 0.05 inf] [--resamples 2000] [--json OUT]

METRICS_JSON: end-to-end runs of EneAD (`+experiment=end_to_end framework=enead`, any
policy), whose episodes record each classification's argmax level and uncertainty u before
the rule (``classifications``). Under another G the rule's decision is ``u > G -> the
hardest level`` on the same images, then the vote over the last ``--vote-window`` decisions
of the route, as enead.pipeline.level_source does; so every G is read off one drive. (The
drive itself was driven under the run's G: a configuration another G picks could change
the ego's path and with it later images; the per-classification figures are exact for
these images.) Prints, per G and per true level: the in-loop accuracy (voted level = true
level), the safe rate (voted >= true) and the voted level's changes per km (an upper bound
on configuration switches: two levels may share a configuration), each accuracy with a 95 %
cluster-bootstrap interval over the routes (a route's repeats resampled together). An
analysis, not a code path: it measures what G costs before a default changes.
"""

from __future__ import annotations

import argparse
import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from enead.pipeline.level_source import vote


def decisions(classifications: list[list[float]], threshold: float, hardest: int) -> list[int]:
    """The paper's rule on recorded (argmax level, u) pairs: u > G -> the hardest level."""
    return [hardest if u > threshold else int(level) for level, u in classifications]


def voted(levels: list[int], window: int) -> list[int]:
    return [vote(levels[max(0, i - window + 1) : i + 1]) for i in range(len(levels))]


def episode_counts(episode: dict, threshold: float, hardest: int, window: int) -> list[float]:
    """[right, safe, classifications, level changes, km] of one drive under G."""
    levels = voted(decisions(episode["classifications"], threshold, hardest), window)
    truth = episode["level"]
    changes = sum(a != b for a, b in zip(levels, levels[1:], strict=False))
    return [
        sum(v == truth for v in levels),
        sum(v >= truth for v in levels),
        len(levels),
        changes,
        episode.get("distance_km", 0.0),
    ]


def cluster_interval(per_route: np.ndarray, resamples: int, seed: int = 0) -> list[float]:
    """95 % percentile interval of sum(right) / sum(count) over routes resampled whole;
    ``per_route``: (routes, 2) of [right, count]."""
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(per_route), (resamples, len(per_route)))
    sums = per_route[picks].sum(axis=1)
    ratios = sums[:, 0] / np.maximum(sums[:, 1], 1)
    return [float(q) for q in np.quantile(ratios, [0.025, 0.975])]


def analyse(episodes: list[dict], thresholds, window: int, hardest: int, resamples: int) -> dict:
    table = {}
    for threshold in thresholds:
        by_level: dict[int, dict[int, list[float]]] = defaultdict(dict)  # level -> route -> counts
        for episode in episodes:
            counts = episode_counts(episode, threshold, hardest, window)
            route = by_level[episode["level"]].setdefault(episode["route"], [0.0] * 5)
            for i, value in enumerate(counts):
                route[i] += value
        rows = {}
        for level, routes in sorted(by_level.items()):
            cells = np.array(list(routes.values()))
            right, safe, count, changes, km = cells.sum(axis=0)
            rows[str(level)] = {
                "routes": len(routes),
                "classifications": int(count),
                "accuracy": right / count,
                "accuracy_ci95": cluster_interval(cells[:, [0, 2]], resamples),
                "safe_rate": safe / count,
                "level_changes_per_km": changes / km if km > 0 else math.nan,
            }
        table["inf" if math.isinf(threshold) else f"{threshold:g}"] = rows
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("metrics", nargs="+", type=Path)
    parser.add_argument("--vote-window", type=int, default=5)
    parser.add_argument("--thresholds", type=float, nargs="+", default=[0.02, 0.03, 0.05, math.inf])
    parser.add_argument("--resamples", type=int, default=2000)
    parser.add_argument("--levels", type=int, default=4, help="k: the hardest level")
    parser.add_argument("--json", type=Path, help="also write the table here")
    args = parser.parse_args()
    episodes = []
    for path in args.metrics:
        recorded = json.loads(path.read_text())["episodes"]
        missing = [e["route"] for e in recorded if not e.get("classifications")]
        if missing:
            raise SystemExit(f"{path}: episodes without recorded classifications: {missing[:5]}")
        episodes += recorded
    table = analyse(episodes, args.thresholds, args.vote_window, args.levels, args.resamples)
    print(f"{len(episodes)} drives; vote over {args.vote_window}")
    print(
        "| G | true level | routes | classifications | in-loop accuracy [95 % CI] | safe "
        "| level changes / km |"
    )
    print("|---|---|---|---|---|---|---|")
    for threshold, rows in table.items():
        for level, row in rows.items():
            low, high = row["accuracy_ci95"]
            print(
                f"| {threshold} | {level} | {row['routes']} | {row['classifications']} | "
                f"{row['accuracy']:.3f} [{low:.3f}, {high:.3f}] | {row['safe_rate']:.3f} | "
                f"{row['level_changes_per_km']:.2f} |"
            )
    if args.json:
        args.json.write_text(json.dumps(table, indent=1))


if __name__ == "__main__":
    main()
