"""The throughput benchmark's env split into its steps and its resets.

    .venv/bin/python tests/benchmarks/throughput_split.py [steps] [--runs 2]

Drives the benchmark's env (throughput_env.py: medium density, random policy, BEVFusion-e
on every frame, tracking on) for ``steps`` decision steps after 100 to warm up, back to
route 0 whenever an episode ends, as the benchmark does, and times the steps and the resets
apart, and within the resets SUMO's own steps (the world's warm-up). Prints, per run,
milliseconds per decision step of each and the steps/s with and without the resets.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np
from throughput_env import throughput_env  # this folder (a script)


def one_run(steps: int) -> str:
    import libsumo

    env = throughput_env("emulated", 1.0, tempfile.mkdtemp())
    rng = np.random.default_rng(0)
    shape = env.action_space["params"].shape
    sumo_step, in_reset = libsumo.simulationStep, [False]
    warmup_s = [0.0]

    def counted(*args):
        started = time.perf_counter()
        try:
            return sumo_step(*args)
        finally:
            if in_reset[0]:
                warmup_s[0] += time.perf_counter() - started

    libsumo.simulationStep = counted
    step_s = reset_s = 0.0
    resets = 0
    try:
        for i in range(steps + 100):
            action = {
                "lane": int(rng.integers(3)),
                "params": rng.uniform(-1, 1, shape).astype(np.float32),
            }
            started = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            if i >= 100:
                step_s += time.perf_counter() - started
            if terminated or truncated:
                in_reset[0], started = i >= 100, time.perf_counter()
                env.reset(options={"route": 0})
                if i >= 100:
                    reset_s += time.perf_counter() - started
                    resets += 1
                in_reset[0] = False
    finally:
        libsumo.simulationStep = sumo_step
        env.close()
    per = 1000.0 / steps
    return (
        f"steps {step_s * per:.3f} ms/step; {resets} resets, {reset_s * per:.3f} ms/step "
        f"({1000.0 * reset_s / max(resets, 1):.0f} ms each, SUMO's warm-up steps "
        f"{100.0 * warmup_s[0] / max(reset_s, 1e-12):.0f} % of them); "
        f"{steps / (step_s + reset_s):.0f} steps/s, {steps / step_s:.0f} without the resets"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("steps", type=int, nargs="?", default=1000)
    parser.add_argument("--runs", type=int, default=2)
    args = parser.parse_args()
    for run in range(args.runs):
        print(f"run {run + 1}: {one_run(args.steps)}", flush=True)


if __name__ == "__main__":
    main()
