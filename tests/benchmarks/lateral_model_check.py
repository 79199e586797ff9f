"""Does the kinematic-ego world drive like the sublane world? Paired, on the same routes.

    .venv/bin/python tests/benchmarks/lateral_model_check.py RUN_DIR [RUN_DIR ...]
        [--routes-count 500] [--workers 2] [--json OUT]

Each RUN_DIR is a decision run (a stage folder of ``make reproduce``:
reports/default/decision/enead); its policy.pt drives every test route of its env settings,
with ``routes.count`` set to ``--routes-count`` (500 = env=at_scale's 100 test routes),
greedily, with the decision stage's seeds (the route index), once with
``decision.env.lateral_model=sublane`` and once with ``kinematic``. The rule driver (IDM +
MOBIL, the rule agent's defaults) drives the same routes in both worlds too. For every
policy it prints each metric in both worlds and the kinematic world's difference with its
paired 95 % bootstrap interval (enead.report.intervals, paired by route and seed), the
verdict "not distinguishable" when the interval holds 0, and the seconds each world took;
then each world's collisions by kind (SUMO's type or the footprints', whether the ego hit or
was hit, whether it was changing lanes). ``--policies`` limits the drivers (``rule`` and the
run folders' names); ``--lane-switch centre`` moves SUMO's ego across at the centre crossing
instead of when its body enters the lane (the ablation of that choice).
Every perception number is emulated.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from multiprocessing import get_context
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from collision_causes import run_settings  # noqa: E402

from enead.report.intervals import compare, pooled  # noqa: E402

WORLDS = ("sublane", "kinematic")
METRICS = (
    ("collision_share", "collided share"),
    ("vel", "VEL m/s"),
    ("ttc_r", "TTC-R %"),
    ("ac", "AC m/s^3"),
    ("dec", "DEC"),
    ("ene_d", "Ene-D kWh/100 km"),
    ("ene_d_steady", "Ene-D steady"),
)


def _policy(name: str, run_dir: Path, env_settings):
    from enead.decision.agents.rule import RuleDriver, RuleSettings
    from enead.decision.module import load_policy

    if name == "rule":
        return RuleDriver(RuleSettings(), 50.0, env_settings.accel_scale_mps2).eval()
    return load_policy(run_dir / "policy.pt")


def drive_all(job: tuple) -> tuple[list[dict], float]:
    """Every test route of one (policy, world): the episodes and the seconds they took."""
    import torch

    from enead.decision.experiment import _drive, _make_env

    name, run_dir, world, routes_count, lane_switch = job
    torch.set_num_threads(1)
    from enead.world.kinematic_ego import KinematicEgoSimulation

    KinematicEgoSimulation.lane_switch = lane_switch
    env_settings, shared, cache_dir, _ = run_settings(run_dir)
    env_settings = replace(
        env_settings,
        lateral_model=world,
        routes=replace(env_settings.routes, count=routes_count),
    )
    env = _make_env(env_settings, "test", shared, cache_dir)
    policy = _policy(name, run_dir, env_settings)
    started, episodes = time.perf_counter(), []
    for route in range(len(env.routes)):
        episode = _drive(policy, env, route, route)
        episode.update(route=route, seed=route, band=episode.get("band"))
        episodes.append(episode)
    env.close()
    return episodes, time.perf_counter() - started


def collision_kinds(episodes: list[dict]) -> dict[str, int]:
    """Collisions by kind: type (SUMO's, or the footprints'), the ego's role, lane change."""
    counts = Counter()
    for e in episodes:
        c = e.get("collision")
        if c:
            found = c.get("found_by", "sumo")
            changing = "changing lane" if c.get("ego_changing_lane") else "in lane"
            counts[f"{c['type']}/{c['ego']}/{found}/{changing}"] += 1
    return dict(counts.most_common())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--routes-count", type=int, default=500)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", type=Path)
    parser.add_argument("--policies", nargs="*")
    parser.add_argument("--lane-switch", choices=("body", "centre"), default="body")
    args = parser.parse_args()
    policies = [("rule", args.runs[0])] + [(run.name, run) for run in args.runs]
    policies = [p for p in policies if not args.policies or p[0] in args.policies]
    jobs = [
        (name, run, world, args.routes_count, args.lane_switch)
        for name, run in policies
        for world in WORLDS
    ]
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        results = dict(zip(jobs, pool.map(drive_all, jobs), strict=True))
    report = {}
    for name, run in policies:
        (sub, sub_s), (kin, kin_s) = (
            results[(name, run, w, args.routes_count, args.lane_switch)] for w in WORLDS
        )
        print(f"\n## {name}: {len(sub)} routes; sublane {sub_s:.0f} s, kinematic {kin_s:.0f} s")
        print("| metric | sublane | kinematic | kinematic - sublane [95 % CI] | verdict |")
        print("|---|---|---|---|---|")
        rows = {}
        for metric, label in METRICS:
            diff = compare(kin, sub, metric, "difference")
            a, b = pooled(sub, metric), pooled(kin, metric)
            low, high = diff["ci95"]
            same = low is not None and low <= 0.0 <= high
            verdict = "not distinguishable" if same else ("higher" if low > 0 else "lower")
            rows[metric] = {"sublane": a, "kinematic": b, **diff, "verdict": verdict}
            print(
                f"| {label} | {a:.3f} | {b:.3f} | {diff['estimate']:+.3f} "
                f"[{low:+.3f}, {high:+.3f}] | {verdict} |"
            )
        kinds = {world: collision_kinds(e) for world, e in (("sublane", sub), ("kinematic", kin))}
        for world, counts in kinds.items():
            print(f"{world} collisions: " + ", ".join(f"{k} {n}" for k, n in counts.items()))
        report[name] = {
            "rows": rows,
            "seconds": {"sublane": sub_s, "kinematic": kin_s},
            "collision_kinds": kinds,
            "collisions": {
                world: [{"route": e["route"], **e["collision"]} for e in eps if e.get("collision")]
                for world, eps in (("sublane", sub), ("kinematic", kin))
            },
        }
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
