"""The driving env's speed against an earlier version of the code, and that both drive alike.

    .venv/bin/python tests/benchmarks/env_speedup.py BASELINE_TREE [steps] [LATERAL_MODEL]
        [--rounds 3]

BASELINE_TREE is a checkout of the earlier code (``git worktree add /tmp/base <commit>``).
Each tree drives the throughput benchmark's env (throughput_env.py: medium density, random
policy) in its own process, in the three modes the benchmark measures, and records every
step's observation and reward, in ``--rounds`` paired rounds that alternate the two trees
(this VM's speed drifts by 1.5x within minutes); the script prints the median steps/s of
both, the median ratio with its range over the rounds (the figure docs/performance.md
records) and the largest difference between the two trajectories,
which is 0 (or rounding, < 1e-9) when the new code computes what the old one did.
LATERAL_MODEL (``sublane`` or ``kinematic``) sets this tree's ``lateral_model``; the baseline
keeps its default. With BASELINE_TREE = ``.`` the ratio is then the one world against the
other in the same code (the trajectories differ: different worlds).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
MODES = (("emulated", 1.0), ("emulated", 0.0), ("ground_truth", 0.0))


def record(mode: str, coast_s: float, steps: int, out: str, lateral_model: str = "") -> None:
    """Drive ``steps`` steps (after 100 to warm up) and save the trajectory and the time."""
    from throughput_env import throughput_env

    world = (lateral_model,) if lateral_model else ()  # an older tree's takes three arguments
    env = throughput_env(mode, coast_s, tempfile.mkdtemp(), *world)
    rng = np.random.default_rng(0)
    shape = env.action_space["params"].shape
    actions = [
        {"lane": int(rng.integers(3)), "params": rng.uniform(-1, 1, shape).astype(np.float32)}
        for _ in range(steps + 100)
    ]
    observations, rewards = [], []
    start = 0.0
    for i, action in enumerate(actions):
        if i == 100:
            start = time.perf_counter()
        observation, reward, terminated, truncated, _ = env.step(action)
        observations.append(observation["observation"])
        rewards.append(reward)
        if terminated or truncated:
            env.reset(options={"route": 0})
    seconds = time.perf_counter() - start
    env.close()
    np.savez(out, observation=np.array(observations), reward=np.array(rewards), seconds=seconds)


def run_tree(
    tree: Path, mode: str, coast_s: float, steps: int, out: str, lateral_model: str = ""
) -> dict:
    env = {**os.environ, "PYTHONPATH": f"{tree / 'src'}{os.pathsep}{tree / 'tests/benchmarks'}"}
    command = [sys.executable, __file__, "--record", mode, str(coast_s), str(steps), out]
    command += [lateral_model] if lateral_model else []
    subprocess.run(command, env=env, check=True, cwd=tree)
    with np.load(out) as data:
        return {name: data[name] for name in data.files}


def main(baseline: Path, steps: int, lateral_model: str = "", rounds: int = 3) -> None:
    """Per mode, ``rounds`` paired rounds (baseline then this tree, alternating, so a drift
    of the machine's speed reaches both): the median steps/s of each and the median ratio
    with its range over the rounds."""
    current = HERE.parent.parent
    with tempfile.TemporaryDirectory() as folder:
        for mode, coast_s in MODES:
            rates, ratios, difference = {"old": [], "new": []}, [], 0.0
            for _ in range(rounds):
                old = run_tree(baseline, mode, coast_s, steps, f"{folder}/old.npz")
                new = run_tree(current, mode, coast_s, steps, f"{folder}/new.npz", lateral_model)
                rates["old"].append(steps / float(old["seconds"]))
                rates["new"].append(steps / float(new["seconds"]))
                ratios.append(rates["new"][-1] / rates["old"][-1])
                difference = max(
                    difference,
                    *(float(np.abs(old[k] - new[k]).max()) for k in ("observation", "reward")),
                )
            print(
                f"{mode:12s} coast {coast_s:.0f} s: baseline {np.median(rates['old']):6.1f} "
                f"steps/s, this tree {np.median(rates['new']):6.1f} steps/s (medians of "
                f"{rounds}), ratio {np.median(ratios):4.2f} (range {min(ratios):4.2f}-"
                f"{max(ratios):4.2f}); largest trajectory difference {difference:.1e}"
            )


if __name__ == "__main__":
    if sys.argv[1] == "--record":
        record(sys.argv[2], float(sys.argv[3]), int(sys.argv[4]), sys.argv[5], *sys.argv[6:7])
    else:
        parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
        parser.add_argument("baseline", type=Path, help="a checkout of the earlier code")
        parser.add_argument("steps", type=int, nargs="?", default=1000, help="steps per round")
        parser.add_argument("lateral_model", nargs="?", default="", help="sublane | kinematic")
        parser.add_argument("--rounds", type=int, default=3, help="paired rounds per mode")
        args = parser.parse_args()
        main(args.baseline.resolve(), args.steps, args.lateral_model, args.rounds)
