"""The ``highway`` backend: highway-env's road and vehicles, driven at 20 Hz.

highway-env's action factory knows no hybrid action, so :class:`HybridHighwayEnv` subclasses
its HighwayEnv and overrides ``define_spaces`` with :class:`HybridAction` (the same Dict
action as the SUMO backend). Its road calls ``act()`` on every vehicle every frame, and a
ControlledVehicle then re-runs its steering controller, which would drop a steering offset
written once; :class:`ParameterizedEgo` therefore keeps the offset and the acceleration as
its own state and applies them in every ``act()``.

Traffic is kept around the ego as on the SUMO backend: vehicles beyond ``window`` are
removed and new ones enter at the window's ends, so the density stays the scenario's. Sizes
per class come from the world config. Ene-D uses the foundation's energy model on the ego's
speed trace (highway-env has no energy model). Axes are mirrored into the traffic world's
convention (y to the left, lane 0 the rightmost).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gymnasium import spaces
from highway_env import utils
from highway_env.envs.common.action import ActionType
from highway_env.envs.highway_env import HighwayEnv
from highway_env.road.lane import LineType, StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle
from highway_env.vehicle.kinematics import Vehicle

from enead.config.schemas import VehicleEnergyParams
from enead.energy.driving import driving_energy
from enead.world.config import VEHICLE_CLASSES, WorldConfig
from enead.world.scenario import ScenarioSpec
from enead.world.sim import EGO_MIN_GAP_M, EGO_SIZE_M, EgoState, Neighbours

FRAME_HZ = 20
ROAD_LENGTH_M = 100_000.0  # long enough for any route


class ParameterizedEgo(ControlledVehicle):
    """Follows its target lane's centre plus a persistent offset, at a held acceleration."""

    LENGTH, WIDTH = EGO_SIZE_M[0], EGO_SIZE_M[1]
    MAX_SPEED = 50.0

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.lateral_offset_m = 0.0  # highway-env's lateral axis: positive to the right
        self.command_accel_mps2 = 0.0

    def act(self, action=None) -> None:
        # Road.act() calls this every frame: re-apply the persistent commands each time
        self.follow_road()
        steering = self.offset_steering(self.target_lane_index, self.lateral_offset_m)
        Vehicle.act(self, {"steering": steering, "acceleration": self.command_accel_mps2})

    def offset_steering(self, lane_index, offset_m: float) -> float:
        """highway-env's steering_control, aimed at ``offset_m`` from the lane centre."""
        lane = self.road.network.get_lane(lane_index)
        s, r = lane.local_coordinates(self.position)
        future_heading = lane.heading_at(s + self.speed * self.TAU_PURSUIT)
        lateral_speed = -self.KP_LATERAL * (r - offset_m)
        heading_command = np.arcsin(np.clip(lateral_speed / utils.not_zero(self.speed), -1, 1))
        heading_ref = future_heading + np.clip(heading_command, -np.pi / 4, np.pi / 4)
        heading_rate = self.KP_HEADING * utils.wrap_to_pi(heading_ref - self.heading)
        slip = np.arcsin(
            np.clip(self.LENGTH / 2 / utils.not_zero(self.speed) * heading_rate, -1, 1)
        )
        steering = np.arctan(2 * np.tan(slip))
        return float(np.clip(steering, -self.MAX_STEERING_ANGLE, self.MAX_STEERING_ANGLE))


class HybridAction(ActionType):
    """The parameterized action: Dict(lane=Discrete(3), params=Box(-1, 1, (3, 2)))."""

    def space(self) -> spaces.Space:
        return spaces.Dict(
            {
                "lane": spaces.Discrete(3),
                "params": spaces.Box(-1.0, 1.0, (3, 2), np.float32),
            }
        )

    @property
    def vehicle_class(self):
        return ParameterizedEgo

    def act(self, action) -> None:  # the DrivingEnv commands the ego through the backend
        pass

    def get_available_actions(self):
        raise TypeError("a hybrid action has no finite list of actions (discrete types do)")


class HybridHighwayEnv(HighwayEnv):
    """HighwayEnv with the hybrid action, the route's speed limit and an empty road."""

    def define_spaces(self) -> None:
        super().define_spaces()  # the observation type; the action factory is bypassed
        self.action_type = HybridAction(self)
        self.action_space = self.action_type.space()

    def _create_road(self) -> None:
        """highway-env's straight road, with the traffic world's lane width (not its 4 m)."""
        lanes, width = self.config["lanes_count"], self.config["lane_width_m"]
        network = RoadNetwork()
        for lane in range(lanes):
            line_types = [
                LineType.CONTINUOUS_LINE if lane == 0 else LineType.STRIPED,
                LineType.CONTINUOUS_LINE if lane == lanes - 1 else LineType.NONE,
            ]
            network.add_lane(
                "0",
                "1",
                StraightLane(
                    [0.0, lane * width],
                    [ROAD_LENGTH_M, lane * width],
                    width=width,
                    line_types=line_types,
                    speed_limit=self.config["speed_limit_mps"],
                ),
            )
        self.road = Road(network=network, np_random=self.np_random)

    def _create_vehicles(self) -> None:
        lane = self.road.network.get_lane(("0", "1", self.config["initial_lane_id"]))
        ego = ParameterizedEgo(
            self.road,
            lane.position(self.config["ego_start_m"], 0.0),
            lane.heading_at(self.config["ego_start_m"]),
            self.config["ego_speed_mps"],
        )
        self.controlled_vehicles = [ego]
        self.road.vehicles.append(ego)

    @classmethod
    def default_config(cls) -> dict:
        config = super().default_config()
        config.update(
            {
                "action": {"type": "DiscreteMetaAction"},  # replaced in define_spaces
                "simulation_frequency": FRAME_HZ,
                "policy_frequency": FRAME_HZ,
                "speed_limit_mps": 30.0,
                "lane_width_m": 3.75,
                "ego_start_m": 400.0,
                "ego_speed_mps": 25.0,
                "offscreen_rendering": True,
            }
        )
        return config


class HighwayBackend:
    """One route at a time on highway-env's road; Ene-D from the foundation's model."""

    name = "highway"
    ego_size_lwh = EGO_SIZE_M

    def __init__(self, world: WorldConfig, energy: VehicleEnergyParams, cache_dir: Path) -> None:
        self.world, self.energy = world, energy
        self.env: HybridHighwayEnv | None = None
        self.time_s = 0.0

    @property
    def step_s(self) -> float:
        return 1.0 / FRAME_HZ

    # -- lifecycle --------------------------------------------------------------------------
    def start(self, scenario: ScenarioSpec) -> None:
        self.close()
        self.scenario = scenario
        self.rng = np.random.default_rng(scenario.seed)
        lanes = scenario.lanes
        self.env = HybridHighwayEnv(
            config={
                "lanes_count": lanes,
                "initial_lane_id": lanes - 1 - lanes // 2,  # the SUMO backend's start lane
                "speed_limit_mps": scenario.speed_limit_mps,
                "lane_width_m": self.world.road.lane_width_m,
                "ego_start_m": self.world.window.half_length_m + 100.0,
                "ego_speed_mps": 0.8 * scenario.speed_limit_mps,
                "duration": scenario.duration_s + 60.0,
            }
        )
        self.env.reset(seed=int(scenario.seed))
        self.road = self.env.road
        self.ego_vehicle: ParameterizedEgo = self.env.vehicle
        self.ego_vehicle.target_speed = scenario.speed_limit_mps
        self._tracks: dict[int, tuple[int, int, tuple[float, float, float]]] = {}
        self._next_track = 0
        self._populate()
        self.time_s = 0.0
        # traffic settles while the ego drives by highway-env's own IDM (a probe vehicle
        # lends its parameters), as SUMO drives the ego during the SUMO backend's warm-up
        probe = IDMVehicle(self.road, self.ego_vehicle.position, speed=0.0)
        probe.target_speed = scenario.speed_limit_mps
        for _ in range(round(min(self.world.warmup_s, 10.0) * FRAME_HZ)):
            front, _ = self.road.neighbour_vehicles(self.ego_vehicle, self.ego_vehicle.lane_index)
            self.ego_vehicle.command_accel_mps2 = float(probe.acceleration(self.ego_vehicle, front))
            self._frame()
        self.time_s = 0.0
        self._speeds, self._accels, self._headings = [], [], []
        ego = self.ego()
        self._last_speed = ego.speed_mps

    def close(self) -> None:
        if self.env is not None:
            self.env.close()
            self.env = None

    # -- traffic ----------------------------------------------------------------------------
    def _lane_width(self) -> float:
        return float(self.road.network.get_lane(("0", "1", 0)).width)

    def _add(self, lane_id: int, x: float) -> None:
        lane = self.road.network.get_lane(("0", "1", lane_id))
        names = list(self.world.classes)
        shares = np.array([self.world.classes[n].share for n in names])
        name = names[int(self.rng.choice(len(names), p=shares / shares.sum()))]
        spec = self.world.classes[name]
        speed = float(self.scenario.speed_limit_mps * self.rng.uniform(0.75, 0.95))
        vehicle = IDMVehicle(
            self.road, lane.position(x, 0.0), lane.heading_at(x), speed, target_speed=speed
        )
        vehicle.LENGTH, vehicle.WIDTH = spec.length_m, spec.width_m
        vehicle.randomize_behavior()
        self.road.vehicles.append(vehicle)
        self._tracks[id(vehicle)] = (
            self._next_track,
            VEHICLE_CLASSES.index(name),
            (spec.length_m, spec.width_m, spec.height_m),
        )
        self._next_track += 1

    def _populate(self) -> None:
        half = self.world.window.half_length_m
        ego_x = self.ego_vehicle.position[0]
        per_lane = self.scenario.density_veh_per_km_lane * 2.0 * half / 1000.0
        for lane_id in range(self.scenario.lanes):
            count = int(round(per_lane))
            edges = np.linspace(ego_x - half, ego_x + half, count + 1)
            for low, high in zip(edges, edges[1:], strict=False):
                x = self.rng.uniform(low + 0.25 * (high - low), high - 0.25 * (high - low))
                ego_lane = self.ego_vehicle.lane_index[2]
                if lane_id == ego_lane and abs(x - ego_x) < 15.0:
                    continue
                self._add(lane_id, x)

    def _maintain_window(self) -> None:
        half = self.world.window.half_length_m
        clearance = self.world.window.spawn_clearance_m
        ego_x = self.ego_vehicle.position[0]
        keep = [self.ego_vehicle]
        for vehicle in self.road.vehicles:
            if vehicle is self.ego_vehicle:
                continue
            if abs(vehicle.position[0] - ego_x) <= half:
                keep.append(vehicle)
            else:
                self._tracks.pop(id(vehicle), None)
        self.road.vehicles = keep
        per_lane = self.scenario.density_veh_per_km_lane * 2.0 * half / 1000.0
        for lane_id in range(self.scenario.lanes):
            xs = sorted(v.position[0] for v in keep[1:] if v.lane_index[2] == lane_id)
            if len(xs) + 1 > per_lane:
                continue
            # enter at whichever window end has the larger gap, out of the sensor's sight
            front = (xs[-1] if xs else ego_x) + 30.0
            back = (xs[0] if xs else ego_x) - 30.0
            if ego_x + half - front > 0 and front - ego_x > clearance:
                self._add(lane_id, max(front, ego_x + clearance + 10.0))
            elif back - (ego_x - half) > 0 and ego_x - back > clearance:
                self._add(lane_id, min(back, ego_x - clearance - 10.0))

    def _frame(self) -> None:
        self.road.act()
        self.road.step(self.step_s)
        self.time_s += self.step_s
        if (
            round(self.time_s * FRAME_HZ) % round(self.world.window.control_period_s * FRAME_HZ)
            == 0
        ):
            self._maintain_window()

    # -- the backend interface ----------------------------------------------------------------
    def control(self, accel_mps2: float, lateral_target_m: float) -> None:
        width = self._lane_width()
        lanes = self.scenario.lanes
        target_lane = int(np.clip(np.rint(lateral_target_m / width), 0, lanes - 1))
        ego = self.ego_vehicle
        ego.target_lane_index = ("0", "1", lanes - 1 - target_lane)
        ego.lateral_offset_m = -(lateral_target_m - target_lane * width)  # right-positive
        ego.command_accel_mps2 = float(accel_mps2)

    def step(self) -> None:
        self._frame()
        ego = self.ego()
        self._speeds.append(ego.speed_mps)
        self._accels.append((ego.speed_mps - self._last_speed) / self.step_s)
        self._headings.append(ego.heading_rad)
        self._last_speed = ego.speed_mps

    def ego(self) -> EgoState:
        v = self.ego_vehicle
        lanes = self.scenario.lanes
        lane_id = v.lane_index[2]
        _, r = v.lane.local_coordinates(v.position)
        heading = -float(v.heading)
        return EgoState(
            xy=(float(v.position[0]), -float(v.position[1])),
            heading_rad=heading,
            speed_mps=max(0.0, float(v.speed)),
            accel_mps2=float(v.action.get("acceleration", 0.0)) if v.action else 0.0,
            lane=lanes - 1 - lane_id,
            lateral_offset_m=-float(r),
            road_position_m=float(v.position[0]),
        )

    def neighbours(self) -> Neighbours:
        rows = []
        ego_x = self.ego_vehicle.position[0]
        reach = self.world.sensor.range_m + 15.0
        for vehicle in self.road.vehicles:
            if vehicle is self.ego_vehicle or abs(vehicle.position[0] - ego_x) > reach:
                continue
            track, class_index, size = self._tracks[id(vehicle)]
            heading = -float(vehicle.heading)
            front = (
                float(vehicle.position[0]) + size[0] / 2.0 * np.cos(heading),
                -float(vehicle.position[1]) + size[0] / 2.0 * np.sin(heading),
            )
            # highway-env moves a vehicle along its heading (up to a small slip angle)
            rows.append((track, class_index, size, front, heading, float(vehicle.speed), 0.0))
        n = len(rows)
        return Neighbours(
            track=np.array([r[0] for r in rows], dtype=np.int64),
            vehicle_class=np.array([r[1] for r in rows], dtype=np.int8),
            size_lwh=np.array([r[2] for r in rows], dtype=float).reshape(n, 3),
            front_xy=np.array([r[3] for r in rows], dtype=float).reshape(n, 2),
            heading_rad=np.array([r[4] for r in rows], dtype=float),
            speed_mps=np.array([r[5] for r in rows], dtype=float),
            lateral_speed_mps=np.array([r[6] for r in rows], dtype=float),
        )

    def min_gap_m(self, track: int) -> float:
        """highway-env's vehicles carry no minGap: SUMO's default, for the near-miss count."""
        return EGO_MIN_GAP_M

    def collided(self) -> bool:
        return bool(self.ego_vehicle.crashed)

    def collision(self) -> dict | None:
        """highway-env records no collider, victim or type: only that the ego crashed."""
        return {"ego": None, "type": "crashed"} if self.ego_vehicle.crashed else None

    def energy_wh(self) -> float:
        """Net energy of the ego's trace since the route started (the foundation's model)."""
        if not self._speeds:
            return 0.0
        headings = np.asarray(self._headings)
        turn = np.zeros_like(headings)
        turn[1:] = (np.diff(headings) + np.pi) % (2 * np.pi) - np.pi
        energy = driving_energy(
            np.asarray(self._speeds),
            np.asarray(self._accels),
            self.step_s,
            self.energy,
            heading_change_rad=turn,
        )
        return energy.net_wh
