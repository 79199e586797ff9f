"""The environment the throughput target is measured on, and the random policy that drives it.

Shared by the benchmark (test_bench_decision.py), the script that takes its step
apart (env_breakdown.py) and the speed-up check (env_speedup.py), so all measure the same env:
`sumo` at medium density, traffic on 600-s routes, perception emulated with the detector
on every frame (levels 3-4's configuration, the most perception work) or ground truth.
"""

from __future__ import annotations

import numpy as np

from enead.decision.env import DrivingEnv

PERCEPTION = {
    "emulated": {
        "mode": "emulated",
        "assignment": "draw",
        "configurations": [{"model": "bevfusion_e", "skip": 0, "interpolation": "linear"}],
    },
    "ground_truth": {"mode": "ground_truth"},
}


def throughput_env(
    mode: str, coast_s: float, cache_dir, lateral_model: str | None = None
) -> DrivingEnv:
    """The env, reset on route 0 with seed 0 (``mode``: a key of PERCEPTION;
    ``lateral_model``: the env's own default when None)."""
    settings = {
        "routes": {"count": 10, "duration_s": 600.0, "bands": ["medium"]},
        "perception": {**PERCEPTION[mode], "tracking": {"coast_s": coast_s}},
    }
    if lateral_model is not None:
        settings["lateral_model"] = lateral_model
    env = DrivingEnv(
        settings,
        cache_dir=cache_dir,
    )
    env.reset(seed=0, options={"route": 0})
    return env


def drive_randomly(env: DrivingEnv, steps: int, rng: np.random.Generator) -> None:
    """``steps`` decision steps of uniformly random actions, back to route 0 at an end."""
    shape = env.action_space["params"].shape
    for _ in range(steps):
        action = {
            "lane": int(rng.integers(3)),
            "params": rng.uniform(-1, 1, shape).astype(np.float32),
        }
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset(options={"route": 0})
