"""Why the MC-dropout uncertainty u is higher in the loop than on the test images.

    .venv/bin/python tests/benchmarks/in_loop_u_shift.py CHECKPOINT MANIFEST SEED METRICS_JSON...
        [--threshold 0.02] [--resamples 2000]

CHECKPOINT, MANIFEST, SEED: a classifier run as tests/benchmarks/override_threshold.py takes
them (its test images are encoded once, the head run T times, MC passes seeded).
METRICS_JSON: end-to-end drives of EneAD with that classifier, whose episodes record every
classification's argmax level and u (``classifications``) and the route's condition,
severity, density and lanes.

A level is a property of the scene's *kind* (condition and severity by default,
enead.perception.levels): test images and routes of one kind share corruption and level and
differ only in what the scene holds (road, traffic, the ego's place in it) and in the image
noise's seed. So the script splits the gap in the share of classifications with u > G
between the two, per true level, into

- the *kind mix*: the share the loop would have if every kind's classifications had its
  test images' share (the test share per kind, weighted by the loop's classifications), and
- the rest, *within kinds*: the loop's share minus that figure (scene content).

It prints per true level and per kind: classifications, the u median and 90 % quantile, the
share with u > G and the argmax accuracy, each share with a 95 % cluster-bootstrap interval
(test images resampled by scenario, drives by route), and, within the loop, the share
above G by density band and lane count. An analysis, not a code path: it finds the cause
before a default (G, or the images) changes.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np
from in_loop_threshold import cluster_interval  # this folder (scripts)
from override_threshold import load

from enead.classifier.experiment import _mc_test


def cluster_share(clusters: list[np.ndarray], resamples: int) -> list[float]:
    """[share, low, high]: the pooled mean of 0/1 values and its 95 % interval, clusters (a
    scenario's images, a route's classifications) resampled whole (in_loop_threshold's)."""
    per_cluster = np.array([[c.sum(), len(c)] for c in clusters], dtype=float)
    share = float(per_cluster[:, 0].sum() / per_cluster[:, 1].sum())
    return [share, *cluster_interval(per_cluster, resamples)]


def test_rows(checkpoint: str, manifest_path: str, seed: int) -> list[dict]:
    """One row per test image: its scenario, kind, true level (1..k), argmax level and u."""
    module, manifest, data = load(checkpoint, manifest_path, seed)
    decision, truth = _mc_test(module, data.test_dataloader())
    spec = {s["key"]: s for s in manifest.scenarios}
    rows = []
    for index, key in enumerate(data.test_scenarios):
        s = spec[key]
        rows.append(
            {
                "cluster": key,
                "kind": f"{s['condition']}/{s['severity']}",
                "level": int(truth[index]) + 1,
                "argmax": int(decision.raw_level[index]) + 1,
                "u": float(decision.uncertainty[index]),
                "density": s["density_veh_per_km_lane"],
                "lanes": s["lanes"],
            }
        )
    return rows


def loop_rows(paths: list[str]) -> list[dict]:
    """One row per classification in the drives: its route, kind, true level, argmax, u."""
    rows = []
    for number, path in enumerate(paths):
        for episode in json.loads(Path(path).read_text())["episodes"]:
            for argmax, u in episode.get("classifications") or []:
                rows.append(
                    {
                        "cluster": f"{number}:{episode['route']}",
                        "kind": f"{episode['condition']}/{episode['severity']}",
                        "level": int(episode["level"]),
                        "argmax": int(argmax),
                        "u": float(u),
                        "density": episode["density_veh_per_km_lane"],
                        "band": episode.get("band"),
                        "lanes": episode["lanes"],
                    }
                )
    return rows


def summary(rows: list[dict], threshold: float, resamples: int) -> dict:
    by_cluster: dict[str, list[dict]] = defaultdict(list)
    for row in rows:
        by_cluster[row["cluster"]].append(row)
    clusters = list(by_cluster.values())
    u = np.array([r["u"] for r in rows])
    return {
        "n": len(rows),
        "clusters": len(clusters),
        "u_median": float(np.median(u)),
        "u_q90": float(np.quantile(u, 0.9)),
        "above": cluster_share(
            [np.array([r["u"] > threshold for r in c]) for c in clusters], resamples
        ),
        "argmax_right": cluster_share(
            [np.array([r["argmax"] == r["level"] for r in c]) for c in clusters], resamples
        ),
    }


def grouped(rows: list[dict], key) -> dict:
    out: dict = defaultdict(list)
    for row in rows:
        out[key(row)].append(row)
    return dict(sorted(out.items()))


def fmt(share: list[float]) -> str:
    return f"{share[0]:.3f} [{share[1]:.3f}, {share[2]:.3f}]"


def line(label: str, s: dict) -> str:
    return (
        f"| {label} | {s['n']} ({s['clusters']}) | {s['u_median']:.4f} | {s['u_q90']:.4f} "
        f"| {fmt(s['above'])} | {fmt(s['argmax_right'])} |"
    )


HEADER = (
    "| {what} | classifications (clusters) | u median | u 90 % | share u > G [95 % CI] "
    "| argmax right [95 % CI] |\n|---|---|---|---|---|---|"
)


def report(test: list[dict], loop: list[dict], threshold: float, resamples: int) -> None:
    test_kinds = grouped(test, lambda r: r["kind"])
    test_above = {k: float(np.mean([r["u"] > threshold for r in v])) for k, v in test_kinds.items()}
    print(f"G = {threshold:g}; test: {len(test)} images; loop: {len(loop)} classifications\n")
    print("## Per true level\n")
    print(HEADER.format(what="true level / where"))
    for level, rows in grouped(loop, lambda r: r["level"]).items():
        tests = [r for r in test if r["level"] == level]
        if tests:
            print(line(f"{level} test images", summary(tests, threshold, resamples)))
        print(line(f"{level} loop", summary(rows, threshold, resamples)))
        mixed = [test_above[r["kind"]] for r in rows if r["kind"] in test_above]
        if mixed:
            print(
                f"| {level} loop's kind mix at the test images' shares | {len(mixed)} | | | "
                f"{np.mean(mixed):.3f} | |"
            )
    print("\n## Per kind (condition / severity)\n")
    print(HEADER.format(what="kind (level) / where"))
    loop_kinds = grouped(loop, lambda r: r["kind"])
    for kind in sorted(set(test_kinds) | set(loop_kinds)):
        for where, rows in (("test", test_kinds.get(kind)), ("loop", loop_kinds.get(kind))):
            if rows:
                label = f"{kind} ({rows[0]['level']}) {where}"
                print(line(label, summary(rows, threshold, resamples)))
    print("\n## In the loop, levels 2 and 3: by density band and by lanes\n")
    print(HEADER.format(what="level / group"))
    for level in (2, 3):
        rows = [r for r in loop if r["level"] == level]
        for name, key in (("band", lambda r: r["band"]), ("lanes", lambda r: r["lanes"])):
            for value, part in grouped(rows, key).items():
                print(line(f"{level} {name} {value}", summary(part, threshold, resamples)))
        tests = [r for r in test if r["level"] == level]
        for value, part in grouped(tests, lambda r: r["lanes"]).items():
            print(line(f"{level} test lanes {value}", summary(part, threshold, resamples)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("checkpoint")
    parser.add_argument("manifest")
    parser.add_argument("seed", type=int)
    parser.add_argument("metrics", nargs="+")
    parser.add_argument("--threshold", type=float, default=0.02)
    parser.add_argument("--resamples", type=int, default=2000)
    args = parser.parse_args()
    test = test_rows(args.checkpoint, args.manifest, args.seed)
    report(test, loop_rows(args.metrics), args.threshold, args.resamples)


if __name__ == "__main__":
    main()
