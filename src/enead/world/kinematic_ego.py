"""The policy-driven ego without SUMO's sublane model: the fast world (issue 20).

SUMO's sublane model (SL2015), which continuous lateral motion of the ego needs inside SUMO,
costs 48-70 us per vehicle and step against 8-19 without it (docs/performance.md). In this
world SUMO runs as the scenario dataset's clips do (LC2013, the traffic's lane changes lasting
``world.lane_change_duration_s``), and EneAD moves the ego sideways itself:

- its lateral position follows the lateral target by SL2015's own rule (``lateral_step``: at
  most maxSpeedLat, the lateral speed changed by at most lcAccelLat per second, and slowed so
  as to stop on the target), which reproduces SUMO's sublane trace of a lane change and of a
  steering offset to the last digit (tests/test_world_kinematic_ego.py);
- SUMO holds the ego on one lane and moves it across (``vehicle.moveTo``, at the same place
  along the road, its speed kept) as soon as its body overlaps the lane it is moving into, so
  the followers there react from then on, as the sublane model's partial occupation makes them
  (moving it at the centre crossing instead left those followers blind: on 100 routes the
  recorded EneAD policy was hit from behind while changing lanes 16 times against 1 in the
  sublane world; docs/world.md);
- the ego's pose is SUMO's lane-centre pose shifted by its offset and turned by its lateral
  motion (as the sublane model turns a vehicle);
- contact is found from the footprints (the ego's against every vehicle within the sensor's
  range), rear-end and side alike, as the sublane world's SUMO finds it from the outlines.

What still differs from the sublane world: SUMO's traffic sees the ego in one lane at a time
(the follower in the lane it leaves stops reacting to it once it has moved across), and the
traffic changes lanes by LC2013. How much that moves the driving metrics is measured, paired by
route (tests/benchmarks/lateral_model_check.py; docs/world.md).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from enead.energy.driving import J_PER_WH, turning_energy_j
from enead.utils.scalar import clamp
from enead.world.config import VEHICLE_CLASSES
from enead.world.geometry import first_contact
from enead.world.network import EDGE_ID
from enead.world.sim import (
    EGO_ACCEL_LAT_MPS2,
    EGO_ID,
    EGO_MAX_SPEED_LAT_MPS,
    EGO_SIZE_M,
    EgoState,
    HighwaySimulation,
)

LATERAL_MODELS = ("sublane", "kinematic")  # decision.env.lateral_model: SUMO's, or this module's
_EPS = 1e-9


def _wrap(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def lateral_step(
    position_m: float,
    speed_mps: float,
    target_m: float,
    dt_s: float,
    max_speed_mps: float = EGO_MAX_SPEED_LAT_MPS,
    accel_mps2: float = EGO_ACCEL_LAT_MPS2,
) -> tuple[float, float]:
    """One step of the ego's lateral motion towards ``target_m``: (position, speed) after it.

    SL2015's rule: the lateral speed moves by at most ``accel * dt`` per step, stays within
    ``max_speed``, and is at most the largest speed on that grid from which braking by
    ``accel * dt`` per step still stops on the target (m steps of the grid cover
    ``dt * g * m (m + 1) / 2``, g = accel * dt); the last step lands on the target.
    """
    remaining = target_m - position_m
    sign = 1.0 if remaining >= 0.0 else -1.0
    remaining = abs(remaining)
    grid = accel_mps2 * dt_s
    towards = speed_mps * sign  # the current lateral speed, positive towards the target
    steps = math.floor((-1.0 + math.sqrt(1.0 + 8.0 * remaining / (dt_s * grid))) / 2.0 + _EPS)
    bound = steps * grid
    speed = max(towards - grid, min(towards + grid, max_speed_mps, bound), -max_speed_mps)
    if speed > 0.0:
        speed = min(speed, remaining / dt_s)
    speed *= sign
    return position_m + speed * dt_s, speed


class KinematicEgoSimulation(HighwaySimulation):
    """A policy-driven scenario whose ego moves sideways by ``lateral_step`` (no sublane model)."""

    sublane_model = False
    lane_switch = "body"  # or "centre": when SUMO moves the ego across (see _sumo_lane)

    def __init__(self, world, scenario, energy, cache_dir) -> None:
        super().__init__(world, scenario, energy, cache_dir, ego_control="policy")
        self.lane_width_m = world.road.lane_width_m
        self.lateral_m = 0.0  # the ego's centre from the centre of lane 0
        self.lateral_speed_mps = 0.0
        self._contact: tuple[int, dict[str, Any] | None] | None = None
        self._driving = False  # the policy drives from t = 0, after the warm-up
        self._lane_heading = 0.0
        self._headings: tuple[float, float] | None = None  # the ego's and its lane's, last step
        self.turning_wh = (0.0, 0.0)  # radial drag SUMO does not see: (consumed, regenerated)

    def _setup(self) -> None:
        super()._setup()
        sumo = self.libsumo.vehicle
        self._held_lane = sumo.getLaneIndex(EGO_ID)
        self.lateral_m = self._held_lane * self.lane_width_m
        self._lateral_target = self.lateral_m
        self._driving = True

    def apply_ego_control(
        self,
        accel_mps2: float,
        lateral_speed_mps: float = 0.0,
        *,
        lateral_target_m: float | None = None,
    ) -> None:
        """The ego's acceleration (SUMO's speed for the next step, as the sublane world) and
        its lateral target (moved by ``lateral_speed_mps`` or set; kept on the road)."""
        dt = self.world.step_s  # the speed from this step's subscription: no extra call
        self.libsumo.vehicle.setSpeed(
            EGO_ID, max(0.0, self.ego_state().speed_mps + accel_mps2 * dt)
        )
        target = self._lateral_target if lateral_target_m is None else float(lateral_target_m)
        road = (self.scenario.lanes - 1) * self.lane_width_m
        self._lateral_target = float(clamp(target + lateral_speed_mps * dt, 0.0, road))

    def step(self) -> None:
        if self._driving:
            self._move_sideways()
        super().step()
        if self._driving:
            self._charge_turning()

    def _charge_turning(self) -> None:
        """SUMO's battery device charges a turning vehicle radial drag from its heading change
        per step (the sublane world's ego turns by its lateral motion, a lane change at 24 m/s
        costing it about 3 Wh); SUMO sees this ego on a lane centre, so the step's energy
        with the ego's own heading change is added against that with the lane's, by the
        energy model that reproduces SUMO's balance (enead.energy.driving.turning_energy_j)."""
        ego = self.ego_state()
        lane_heading = self._lane_heading
        previous, self._headings = self._headings, (ego.heading_rad, lane_heading)
        if previous is None:
            return
        own_turn = _wrap(ego.heading_rad - previous[0])
        lane_turn = _wrap(lane_heading - previous[1])
        if own_turn == lane_turn:  # no change of lateral speed: SUMO charged it all
            return
        extra_j = turning_energy_j(
            ego.speed_mps, ego.accel_mps2, self.world.step_s, self.energy, own_turn, lane_turn
        )
        extra_wh = extra_j / J_PER_WH
        self.turning_wh = (
            self.turning_wh[0] + max(extra_wh, 0.0),
            self.turning_wh[1] + max(-extra_wh, 0.0),
        )

    def battery_energy_wh(self) -> tuple[float, float]:
        """SUMO's battery totals (consumed, regenerated) with the radial drag of the ego's own
        turning added (``_charge_turning``)."""
        consumed, regenerated = super().battery_energy_wh()
        return consumed + self.turning_wh[0], regenerated + self.turning_wh[1]

    def _move_sideways(self) -> None:
        self.lateral_m, self.lateral_speed_mps = lateral_step(
            self.lateral_m, self.lateral_speed_mps, self._lateral_target, self.world.step_s
        )
        lane = self._sumo_lane()
        if lane != self._held_lane:
            self._move_to_lane(lane, (lane - self._held_lane) * self.lane_width_m)
            self._held_lane = lane

    def _sumo_lane(self) -> int:
        """The lane SUMO holds the ego on. ``lane_switch = "body"``: the lane it is moving
        into as soon as its body overlaps that lane (the followers there react from then on,
        as the sublane model's partial occupation makes them), else its centre's lane;
        ``"centre"``: always its centre's lane (followers react from the centre crossing)."""
        lane = self._lane_of(self.lateral_m)
        if self.lane_switch == "centre":
            return lane
        offset = self.lateral_m - lane * self.lane_width_m
        overlaps = abs(offset) > (self.lane_width_m - EGO_SIZE_M[1]) / 2.0
        towards = offset * self.lateral_speed_mps > 0.0
        neighbour = lane + (1 if offset > 0.0 else -1)
        if overlaps and towards and 0 <= neighbour < self.scenario.lanes:
            return neighbour
        return lane

    def _lane_of(self, lateral_m: float) -> int:
        lane = int(math.floor(lateral_m / self.lane_width_m + 0.5))
        return min(max(lane, 0), self.scenario.lanes - 1)

    def _move_to_lane(self, lane: int, shift_m: float) -> None:
        """Move SUMO's ego onto ``lane``, at the place along the road beside its front."""
        vehicle = self.libsumo.vehicle
        x, y = vehicle.getPosition(EGO_ID)
        heading = math.radians(90.0 - vehicle.getAngle(EGO_ID))
        _, position, _ = self.libsumo.simulation.convertRoad(
            x - shift_m * math.sin(heading), y + shift_m * math.cos(heading)
        )
        vehicle.moveTo(EGO_ID, f"{EDGE_ID}_{lane}", position)

    def _read_ego_state(self) -> EgoState:
        """The ego's pose with its lateral offset (read once per step, as SUMO's is)."""
        return self._offset_pose(super()._read_ego_state())

    def _offset_pose(self, state: EgoState) -> EgoState:
        """SUMO's pose (the front on the lane centre, the lane's heading) shifted by the ego's
        offset from that lane's centre and turned by its lateral motion."""
        offset = self.lateral_m - state.lane * self.lane_width_m
        lane_heading = self._lane_heading = state.heading_rad
        heading = lane_heading + math.atan2(self.lateral_speed_mps, max(state.speed_mps, 0.1))
        half = EGO_SIZE_M[0] / 2.0
        front_x = state.xy[0] + half * math.cos(lane_heading) - offset * math.sin(lane_heading)
        front_y = state.xy[1] + half * math.sin(lane_heading) + offset * math.cos(lane_heading)
        lane = self._lane_of(self.lateral_m)
        return EgoState(
            xy=(front_x - half * math.cos(heading), front_y - half * math.sin(heading)),
            heading_rad=heading,
            speed_mps=state.speed_mps,
            accel_mps2=state.accel_mps2,
            lane=lane,
            lateral_offset_m=self.lateral_m - lane * self.lane_width_m,
            road_position_m=state.road_position_m,
        )

    # -- contact ----------------------------------------------------------------------------
    def ego_collided(self) -> bool:
        """Contact, from the footprints alone: SUMO's own check compares positions along a
        lane, and the ego it holds on the lane it is moving into would overlap a vehicle
        beside it there before their bodies meet."""
        return self._footprint_contact() is not None

    def ego_collision(self) -> dict[str, Any] | None:
        return self._footprint_contact()

    def _footprint_contact(self) -> dict[str, Any] | None:
        """The first neighbour whose footprint touches the ego's, described as SUMO describes
        a collision (computed once per step)."""
        if self._contact is not None and self._contact[0] == self._steps:
            return self._contact[1]
        ego, others = self.ego_state(), self.neighbours()
        direction = np.stack([np.cos(others.heading_rad), np.sin(others.heading_rad)], axis=-1)
        centres = others.front_xy - direction * others.size_lwh[:, :1] / 2.0
        i = first_contact(
            ego.xy,
            ego.heading_rad,
            EGO_SIZE_M[0],
            EGO_SIZE_M[1],
            centres,
            others.heading_rad,
            others.size_lwh[:, 0],
            others.size_lwh[:, 1],
        )
        record = None if i < 0 else self._describe_contact(ego, centres[i], others, i)
        self._contact = (self._steps, record)
        return record

    def _describe_contact(self, ego: EgoState, centre, others, i: int) -> dict[str, Any]:
        cos, sin = math.cos(ego.heading_rad), math.sin(ego.heading_rad)
        dx, dy = centre[0] - ego.xy[0], centre[1] - ego.xy[1]
        along, across = cos * dx + sin * dy, -sin * dx + cos * dy
        alongside = abs(along) < (EGO_SIZE_M[0] + others.size_lwh[i, 0]) / 2.0 - 0.5
        if alongside:  # the one moving sideways into the other hit it
            ego_hit = self.lateral_speed_mps * across > 0.0
        else:
            ego_hit = along > 0.0
        return {
            "ego": "collider" if ego_hit else "victim",
            "type": "side" if alongside else "collision",
            "other_class": VEHICLE_CLASSES[int(others.vehicle_class[i])],
            "ego_speed_mps": float(ego.speed_mps),
            "other_speed_mps": float(others.speed_mps[i]),
            "bumper_gap_m": None,
            "found_by": "footprints",
        }
