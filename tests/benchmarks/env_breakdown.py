"""Where a decision step's time goes: wall-clock per component of the emulated, tracked env.

    .venv/bin/python tests/benchmarks/env_breakdown.py [steps] [--ground-truth] [--kinematic]

Wraps the env's per-frame pieces with timers (no profiler, so no profiler overhead) and
prints milliseconds per decision step (two 20 Hz frames), BEVFusion-e on every frame at
medium density under a random policy, as the throughput benchmark drives it. Nested pieces
are included in their parents (the compiled one-frame pass, occlusion included, inside
``snapshot``). ``--ground-truth``
drives the same env with perception switched to ground truth: what is left is the floor
that no perception work can lower (SUMO, its reads and the env's own bookkeeping).
``--kinematic`` drives it with ``lateral_model=kinematic`` (SUMO without its sublane model;
enead.world.kinematic_ego), timing that world's own pieces too.
"""

from __future__ import annotations

import collections
import functools
import sys
import tempfile
import time

import libsumo
import numpy as np
from throughput_env import drive_randomly, throughput_env  # this folder (a script)

import enead.decision.env as env_module
import enead.decision.onboard as onboard
import enead.perception.streaming as streaming
import enead.perception.tracking as tracking
import enead.world.clip as clip
import enead.world.kinematic_ego as kinematic_ego
import enead.world.sim as sim
import enead.world.window as window

spent: dict[str, float] = collections.defaultdict(float)
calls: collections.Counter = collections.Counter()


def timed(owner, name: str, label: str | None = None) -> None:
    """Wrap ``owner.name`` with a timer: its seconds into ``spent``, its calls into ``calls``
    (under ``label``). Also training_breakdown.py's."""
    original = getattr(owner, name)

    @functools.wraps(original)
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            spent[label or name] += time.perf_counter() - start
            calls[label or name] += 1

    setattr(owner, name, wrapper)


def main(steps: int = 1000, ground_truth: bool = False, kinematic: bool = False) -> None:
    ego = kinematic_ego.KinematicEgoSimulation
    for owner, name, label in (
        (env_module.DrivingEnv, "step", "env.step (all)"),
        (onboard, "snapshot", "snapshot"),
        (clip, "one_frame_boxes", "  one-frame pass (occlusion in it)"),
        (streaming.StreamingEmulator, "step", "streaming emulator"),
        (tracking.ObjectTracker, "update", "tracker"),
        (env_module, "surroundings", "slots (perceived and true)"),
        (sim.HighwaySimulation, "step", "SUMO step"),
        (libsumo, "simulationStep", "  libsumo.simulationStep"),
        (window.TrafficWindow, "maintain", "  the traffic window's controller"),
        (sim.HighwaySimulation, "neighbours", "SUMO neighbours"),
        (sim.HighwaySimulation, "ego_state", "SUMO ego state"),
        (sim.HighwaySimulation, "apply_ego_control", "SUMO control"),
        (ego, "step", "kinematic: SUMO step + the ego's own"),
        (ego, "_charge_turning", "  kinematic: turning energy"),
        (ego, "_footprint_contact", "kinematic: footprint contact"),
        (ego, "apply_ego_control", "kinematic: control"),
    ):
        timed(owner, name, label)
    mode = "ground_truth" if ground_truth else "emulated"
    world = ("kinematic",) if kinematic else ()
    env = throughput_env(mode, 1.0, tempfile.mkdtemp(), *world)
    rng = np.random.default_rng(0)
    drive_randomly(env, 100, rng)  # warm up
    spent.clear()
    drive_randomly(env, steps, rng)
    env.close()
    for label, seconds in sorted(spent.items(), key=lambda item: -item[1]):
        print(f"{label:28s} {1000 * seconds / steps:6.3f} ms per step")


if __name__ == "__main__":
    numbers = [a for a in sys.argv[1:] if not a.startswith("--")]
    main(
        int(numbers[0]) if numbers else 1000,
        ground_truth="--ground-truth" in sys.argv[1:],
        kinematic="--kinematic" in sys.argv[1:],
    )
