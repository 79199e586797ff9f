"""What an episode's reset costs against its steps, on the default training routes.

    .venv/bin/python tests/benchmarks/env_reset_cost.py [episodes]

Drives ``episodes`` training episodes of the default env (40-s routes, emulated perception)
with a keep-lane, zero-acceleration policy (it rarely crashes, so the episodes run their
full length) and prints the mean reset (SUMO's start-up and the world's warm-up, which
libsumo repeats for every route) and step times, and the resets' share of the env's time.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from enead.decision.env import DrivingEnv


def main(episodes: int = 12) -> None:
    env = DrivingEnv({}, split="train")
    keep = {"lane": 1, "params": np.zeros(env.action_space["params"].shape, np.float32)}
    env.reset(seed=0)  # the first start pays the one-off preflight: not counted
    reset_s = step_s = 0.0
    steps = 0
    for _ in range(episodes):
        started = time.perf_counter()
        env.reset()
        reset_s += time.perf_counter() - started
        started, done = time.perf_counter(), False
        while not done:
            _, _, terminated, truncated, _ = env.step(keep)
            steps, done = steps + 1, terminated or truncated
        step_s += time.perf_counter() - started
    env.close()
    print(
        f"{episodes} resets: {1000 * reset_s / episodes:.0f} ms each; {steps} steps: "
        f"{1000 * step_s / steps:.2f} ms each; resets {reset_s / (reset_s + step_s):.0%} of "
        "the env's time"
    )


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:]))
