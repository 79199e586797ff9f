"""Whether a saved SUMO warm-up state drives on as the warmed-up simulation does.

    .venv/bin/python tests/benchmarks/sumo_state_check.py [steps] [--no-replay]

A reset costs SUMO's start-up and the world's 400 warm-up steps; loading a state saved once
per route (``simulation.saveState`` / ``loadState``) would skip the warm-up, but only if the
episode then equals the one driven on from the warm-up itself. This script warms one
medium-density scenario up, saves SUMO's state (``--save-state.precision 17``,
``--save-state.rng``) and the simulation's own Python state, drives ``steps`` steps with a
fixed control sequence, then starts SUMO anew, loads the state and drives the same steps.
It prints the first step where the ego and where the traffic (the neighbours, sorted by
track) differ. The vehicle types' car-following values are replayed from the saved
simulation after the load (SUMO writes sigma and tau with two decimals whatever the
precision); ``--no-replay`` leaves them as the state file has them. It also prints what a
start costs with the warm-up, without it, and what ``loadState`` takes.
"""

from __future__ import annotations

import copy
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from enead.config import compose_groups
from enead.world.scenario import ScenarioSpec
from enead.world.sim import EGO_ID, HighwaySimulation

TYPE_VALUES = ("Length", "Width", "Height", "Tau", "Imperfection", "MinGap", "SpeedFactor")
TYPE_VALUES += ("SpeedDeviation", "Accel", "Decel", "MaxSpeed")
STATE_OPTIONS = ["--save-state.precision", "17", "--save-state.rng", "true"]
PYTHON_STATE_SKIPPED = ("libsumo", "_tmp", "_tc", "world", "scenario", "energy")


class _Saving(HighwaySimulation):
    def _arguments(self, additional: Path) -> list[str]:
        return super()._arguments(additional) + STATE_OPTIONS


def drive(sim: HighwaySimulation, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(ego rows, neighbour rows) of ``steps`` steps under a fixed control sequence."""
    ego, traffic = [], []
    for k in range(steps):
        sim.apply_ego_control(0.5 * np.sin(k / 30), lateral_target_m=3.2 * (1 + (k // 150) % 2))
        sim.step()
        state, near = sim.ego_state(), sim.neighbours()
        order = np.argsort(near.track)
        rows = np.column_stack([near.track[order], near.front_xy[order], near.speed_mps[order]])
        ego.append([*state.xy, state.speed_mps])
        traffic.append(np.pad(rows.ravel()[:60], (0, max(0, 60 - rows.size))))
    return np.array(ego), np.array(traffic)


def first_difference(a: np.ndarray, b: np.ndarray) -> str:
    differs = np.abs(a - b).max(axis=1) > 0
    return f"step {int(np.argmax(differs))}" if differs.any() else "none"


def main(steps: int = 400, replay: bool = True) -> None:
    _, groups = compose_groups("world", "energy")
    world, energy, cache = groups["world"], groups["energy"], tempfile.mkdtemp()
    scenario = ScenarioSpec(0, 123, 3, 30.0, 35.0, "clear", 0, 40.0)
    state_file = str(Path(cache) / "warm.xml")
    with _Saving(world, scenario, energy, cache, ego_control="policy"):
        pass  # the first start builds the network and checks SUMO: not counted
    sim = _Saving(world, scenario, energy, cache, ego_control="policy")
    started = time.perf_counter()
    sim.start()
    warm_start_s = time.perf_counter() - started
    sim.libsumo.simulation.saveState(state_file)
    types = sim.libsumo.vehicletype
    values = {t: {v: getattr(types, "get" + v)(t) for v in TYPE_VALUES} for t in types.getIDList()}
    python_state = {
        k: copy.deepcopy(v) for k, v in sim.__dict__.items() if k not in PYTHON_STATE_SKIPPED
    }
    warmed = drive(sim, steps)
    sim.close()

    loaded = _Saving(world, scenario, energy, cache, ego_control="policy")
    loaded._setup = lambda: None  # start SUMO only: the state replaces the warm-up
    started = time.perf_counter()
    loaded.start()
    bare_start_s = time.perf_counter() - started
    sumo = loaded.libsumo
    started = time.perf_counter()
    sumo.simulation.loadState(state_file)
    load_s = time.perf_counter() - started
    loaded.__dict__.update(copy.deepcopy(python_state))
    for type_id, settings in values.items() if replay else ():
        for name, value in settings.items():
            getattr(sumo.vehicletype, "set" + name)(type_id, value)
    sumo.vehicle.setLaneChangeMode(EGO_ID, 0)
    sumo.vehicle.setSpeedMode(EGO_ID, 0)
    loaded._subscribe()
    restored = drive(loaded, steps)
    loaded.close()
    print(
        f"start with the warm-up {warm_start_s:.3f} s, without it {bare_start_s:.3f} s; "
        f"loadState {load_s:.3f} s"
    )
    print(f"{steps} steps; types replayed: {replay}")
    print(f"first difference, ego:    {first_difference(warmed[0], restored[0])}")
    print(f"first difference, traffic: {first_difference(warmed[1], restored[1])}")


if __name__ == "__main__":
    arguments = [a for a in sys.argv[1:] if not a.startswith("--")]
    main(int(arguments[0]) if arguments else 400, "--no-replay" not in sys.argv)
