"""The traffic window around the ego: its density held at the scenario's, whatever the road.

SUMO simulates only a window of ``world.window.half_length_m`` on each side of the ego. Every
control period :meth:`TrafficWindow.maintain` measures the density in it, removes the
vehicles beyond it, holds the front zone's vehicles at a queue speed while the window is
below its density (the congestion downstream that makes real traffic dense), and inserts
vehicles into the lanes that lack most, out of the sensor's sight. The simulation it works
on (enead.world.sim.HighwaySimulation) owns SUMO, the vehicle types and their random draws;
this class owns the controller's state.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from enead.world.config import WorldConfig
from enead.world.scenario import ScenarioSpec

if TYPE_CHECKING:
    from enead.world.sim import HighwaySimulation


class TrafficWindow:
    """The window controller's state: target, measured densities, held vehicles."""

    def __init__(self, world: WorldConfig, scenario: ScenarioSpec, ego_id: str) -> None:
        self.world, self.scenario, self.ego_id = world, scenario, ego_id
        half = world.window.half_length_m
        self.target_per_lane = scenario.density_veh_per_km_lane * 2.0 * half / 1000.0
        self.measured: list[float] = []  # veh/km/lane around the ego, per control period
        self.refused_insertions = 0  # vehicles SUMO could not insert safely
        self.held: set[str] = set()  # vehicles held at the queue speed
        self.queue_speed_mps = scenario.speed_limit_mps

    def start_queue(self, mean_length_m: float, mean_min_gap_m: float, headway_s: float) -> None:
        """The queue speed at the car-following equilibrium of the scenario's density:
        spacing = length + gap + v tau (see :meth:`hold_queue`)."""
        spacing = 1000.0 / self.scenario.density_veh_per_km_lane
        self.queue_speed_mps = max(2.0, (spacing - mean_length_m - mean_min_gap_m) / headway_s)

    def drop_pending(self, sim: HighwaySimulation) -> None:
        """Remove the insertions SUMO refused (it could not place them safely)."""
        sumo = sim.libsumo
        pending = sumo.simulation.getPendingVehicles()
        self.refused_insertions += len(pending)
        for vehicle_id in pending:
            sumo.vehicle.remove(vehicle_id)
            sim.vehicles.pop(vehicle_id, None)

    def maintain(self, sim: HighwaySimulation) -> None:
        """Measure the density around the ego; remove far vehicles; fill the lanes that lack."""
        sumo, window = sim.libsumo, self.world.window
        self.drop_pending(sim)
        half, clearance = window.half_length_m, window.spawn_clearance_m
        ego_s = sumo.vehicle.getLanePosition(self.ego_id)
        lanes = self.scenario.lanes
        on_lane: list[list[float]] = [[] for _ in range(lanes)]
        ids, positions = [], []
        for vehicle_id in sumo.vehicle.getIDList():
            if vehicle_id == self.ego_id:
                continue
            s = sumo.vehicle.getLanePosition(vehicle_id)
            if abs(s - ego_s) > half:
                sumo.vehicle.remove(vehicle_id)
                sim.vehicles.pop(vehicle_id, None)
                self.held.discard(vehicle_id)
                continue
            on_lane[sumo.vehicle.getLaneIndex(vehicle_id)].append(s)
            ids.append(vehicle_id)
            positions.append(s)
        count = len(ids) + 1  # the ego is traffic too
        density = count / (2.0 * half / 1000.0) / lanes
        self.measured.append(density)
        self.hold_queue(sim, ids, positions, ego_s + half - window.queue_zone_m, density)
        # fill the lanes that lack most, until the window holds the target count
        target = self.target_per_lane
        ego_lane = sumo.vehicle.getLaneIndex(self.ego_id)
        lack = np.array([target - len(on_lane[lane]) - (lane == ego_lane) for lane in range(lanes)])
        for _ in range(int(round(target * lanes - count))):
            lane = int(np.argmax(lack))
            vehicle_type = sim.draw_type()
            spot = spawn_spot(
                sorted(on_lane[lane]),
                ego_s,
                half,
                clearance,
                2.0 * (vehicle_type.size_lwh[0] + 3.0),
            )
            lack[lane] -= 1.0
            if spot is not None:
                sim.add(lane, spot, vehicle_type)
                on_lane[lane].append(spot)

    def hold_queue(
        self,
        sim: HighwaySimulation,
        ids: list[str],
        positions: list[float],
        front: float,
        density: float,
    ) -> None:
        """Stand in for downstream congestion when the window is below its density.

        Above capacity, real traffic is dense because something downstream holds it back.
        Vehicles in the window's front zone are held at a queue speed that a slow integral
        controller lowers while the density around the ego is below target and raises again
        when it is above; at free-flow densities the speed climbs to the limit and nothing
        is held.
        """
        sumo, limit = sim.libsumo, self.scenario.speed_limit_mps
        wanted = self.scenario.density_veh_per_km_lane
        error = (wanted - density) / wanted
        self.queue_speed_mps = float(
            np.clip(self.queue_speed_mps * (1.0 - 0.15 * error), 1.0, 1.2 * limit)
        )
        held = self.queue_speed_mps < limit
        for vehicle_id, s in zip(ids, positions, strict=True):
            if held and s > front:
                sumo.vehicle.setMaxSpeed(vehicle_id, self.queue_speed_mps)
                self.held.add(vehicle_id)
            elif vehicle_id in self.held:
                sumo.vehicle.setMaxSpeed(vehicle_id, sim.vehicles[vehicle_id].max_speed)
                self.held.discard(vehicle_id)


def spawn_spot(
    positions: list[float], ego_s: float, half: float, clearance: float, min_gap: float
) -> float | None:
    """The middle of the largest gap in the window, out of the sensor's sight.

    A gap must hold a vehicle with room to spare on both sides; SUMO refuses an unsafe
    insertion (the vehicle is dropped at the next control period), so at high density
    vehicles mostly enter where traffic leaves the window.
    """
    bounds = [ego_s - half, *positions, ego_s + half]
    best_gap, best = 0.0, None
    for s0, s1 in zip(bounds, bounds[1:], strict=False):
        middle = 0.5 * (s0 + s1)
        inside = abs(middle - ego_s) <= half and abs(middle - ego_s) >= clearance
        if inside and s1 - s0 > best_gap:
            best_gap, best = s1 - s0, middle
    if best is None or best_gap < min_gap or best < 1.0:
        return None
    return best
