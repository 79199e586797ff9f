"""What one SUMO step costs per vehicle, with and without the sublane model.

    .venv/bin/python tests/benchmarks/sumo_cost.py [routes] [steps]

The driving env's floor (docs/performance.md): whatever perception costs, SUMO steps the
ego's traffic window twice per decision. This measures ``libsumo.simulationStep`` alone
(no window controller, no reads) on the env's first ``routes`` training-split routes after
the world's warm-up, in three set-ups of the same scenario: the policy-driven env's
(``--lateral-resolution`` = one lane: the sublane model, SL2015, which the ego's continuous
lateral motion and SUMO's side-collision check need), a finer 0.8 m resolution, and no
sublane model at all (LC2013, as the scenario dataset's clips run), and the env's with the
traffic's lane changes turned off (``laneChangeMode 0``: how much of the sublane model's cost
is its lane-change search). Each set-up in a fresh simulation; milliseconds per step and
microseconds per vehicle.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace

from enead.config import compose_groups
from enead.decision.env import EnvSettings
from enead.world.scenario import draw_scenarios
from enead.world.sim import EGO_ID, HighwaySimulation


def main(routes: int = 6, steps: int = 600) -> None:
    import libsumo

    cfg, shared = compose_groups("world", "energy")
    world, energy = shared["world"], shared["energy"]
    env = EnvSettings()
    half = env.window_half_length_m
    world = replace(
        world,
        window=replace(
            world.window,
            half_length_m=half,
            spawn_clearance_m=min(world.window.spawn_clearance_m, half - 70.0),
        ),
    )
    drawn = [r for r in draw_scenarios(world, env.routes, env.route_seed) if r.split == "train"]
    setups = {
        "sublane, 1 per lane (the env)": ("policy", world.road.lane_width_m, True),
        "sublane, 0.8 m": ("policy", 0.8, True),
        "no sublane model": ("sumo", None, True),
        "the env's, traffic lane changes off": ("policy", world.road.lane_width_m, False),
    }
    header = ("route", "veh/km/lane", "lanes", "vehicles", "set-up", "ms/step", "us/vehicle")
    print("| " + " | ".join(header) + " |")
    print("|---" * len(header) + "|")
    for route in drawn[:routes]:
        for name, (control, resolution, lane_changes) in setups.items():
            config = replace(world, lateral_resolution_m=resolution) if resolution else world
            sim = HighwaySimulation(config, route, energy, cfg.paths.cache_dir, ego_control=control)
            sim.start()
            ids = libsumo.vehicle.getIDList()
            if not lane_changes:
                for vehicle in ids:
                    if vehicle != EGO_ID:
                        libsumo.vehicle.setLaneChangeMode(vehicle, 0)
            vehicles = len(ids)
            started = time.perf_counter()
            for _ in range(steps):
                libsumo.simulationStep()
            ms = (time.perf_counter() - started) / steps * 1000.0
            sim.close()
            print(
                f"| {route.index} | {route.density_veh_per_km_lane:.1f} | {route.lanes} "
                f"| {vehicles} | {name} | {ms:.3f} | {1000.0 * ms / vehicles:.0f} |",
                flush=True,
            )


if __name__ == "__main__":
    numbers = [int(a) for a in sys.argv[1:]]
    main(*numbers)
