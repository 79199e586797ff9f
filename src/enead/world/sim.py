"""One scenario in SUMO (through libsumo, in this process) at 20 Hz.

Traffic is simulated in a window around the ego, held at the scenario's density
(enead.world.window). libsumo holds one simulation per process: this class refuses a second
one, and closes libsumo on every exit path so the next one can start.
"""

from __future__ import annotations

import logging
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from enead.config.schemas import VehicleEnergyParams
from enead.energy.sumo import vtype_xml
from enead.utils.scalar import clamp, heading_rad
from enead.world.config import VEHICLE_CLASSES, WorldConfig
from enead.world.network import EDGE_ID, SumoStartError, network_path, preflight
from enead.world.scenario import ScenarioSpec
from enead.world.window import TrafficWindow

log = logging.getLogger(__name__)

EGO_ID = "ego"
ROUTE_ID = "highway_route"
CLASS_INDEX = {name: index for index, name in enumerate(VEHICLE_CLASSES)}
# Kia Soul EV 2020 body (the energy model's vehicle): 4195 x 1800 x 1605 mm.
EGO_SIZE_M = (4.195, 1.8, 1.605)
# SUMO's default minGap of the ego's vType (passenger): the gap its default rule registers a
# collision below when the ego follows (world.collision_min_gap_factor = null)
EGO_MIN_GAP_M = 2.5
# The ego's lateral motion in the sublane model (SL2015): at most maxSpeedLat, changed by at
# most lcAccelLat per second (SUMO's default, not set here); enead.world.kinematic_ego moves
# the ego by the same rule where the sublane model is off
EGO_MAX_SPEED_LAT_MPS = 2.0
EGO_ACCEL_LAT_MPS2 = 1.0


@dataclass
class Neighbours:
    """Other vehicles near the ego in one step, in SUMO's global frame."""

    track: np.ndarray  # int64 track ids
    vehicle_class: np.ndarray  # int8 index into VEHICLE_CLASSES
    size_lwh: np.ndarray  # (n, 3) length, width, height
    front_xy: np.ndarray  # (n, 2) SUMO positions are front-bumper centres
    heading_rad: np.ndarray  # mathematical heading (0 = +x, counter-clockwise)
    speed_mps: np.ndarray
    lateral_speed_mps: np.ndarray  # positive = to the left


@dataclass
class EgoState:
    xy: tuple[float, float]  # centre of the ego's footprint
    heading_rad: float
    speed_mps: float
    accel_mps2: float
    lane: int
    lateral_offset_m: float  # from the lane centre, positive = left
    road_position_m: float


def _heading(angle_deg: float | np.ndarray) -> float | np.ndarray:
    """SUMO's navigation angle (0 = north, clockwise, degrees) as a mathematical heading."""
    return np.deg2rad(90.0 - np.asarray(angle_deg))


@dataclass
class _VehicleType:
    name: str
    vehicle_class: int
    size_lwh: tuple[float, float, float]
    max_speed: float
    min_gap_m: float = EGO_MIN_GAP_M  # SUMO's default, until a driver type sets its own


class HighwaySimulation:
    """A running scenario. Use as a context manager; ``step()`` advances 1/20 s."""

    _active: ClassVar[HighwaySimulation | None] = None
    sublane_model: ClassVar[bool] = True  # policy mode runs SUMO's sublane model (SL2015)

    def __init__(
        self,
        world: WorldConfig,
        scenario: ScenarioSpec,
        energy: VehicleEnergyParams,
        cache_dir: str | Path,
        *,
        ego_control: str = "sumo",
    ) -> None:
        if ego_control not in ("sumo", "policy"):
            raise ValueError(f"ego_control = {ego_control!r}; choose 'sumo' or 'policy'")
        self.world, self.scenario, self.energy = world, scenario, energy
        self.cache_dir = Path(cache_dir)
        self.ego_control = ego_control
        self.rng = np.random.default_rng(scenario.seed)
        self.time_s = 0.0
        self._types: dict[str, list[_VehicleType]] = {}
        self.vehicles: dict[str, _VehicleType] = {}  # id -> type, of the vehicles we inserted
        self._next_id = 0
        self._lateral_target: float | None = None  # policy mode
        self._steps = 0  # SUMO steps done: the per-step reads below are cached by it
        self._ego_at = self._neighbours_at = -1
        self._control_every = max(1, round(world.window.control_period_s / world.step_s))
        self.window = TrafficWindow(world, scenario, EGO_ID)
        self._tmp: tempfile.TemporaryDirectory | None = None
        self.libsumo = None

    # -- lifecycle --------------------------------------------------------------------------
    def __enter__(self) -> HighwaySimulation:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _arguments(self, additional: Path) -> list[str]:
        network = network_path(self.scenario.lanes, self.world.road.lane_width_m, self.cache_dir)
        arguments = [
            "--net-file",
            str(network),
            "--additional-files",
            str(additional),
            "--step-length",
            f"{self.world.step_s:g}",
            "--seed",
            str(self.scenario.seed),
            "--no-warnings",
            "true",
            "--collision.action",
            "warn",
            "--time-to-teleport",
            "-1",  # no teleports: a jam stays a jam
        ]
        if self.world.collision_min_gap_factor is not None:
            arguments += ["--collision.mingap-factor", f"{self.world.collision_min_gap_factor:g}"]
        if self.ego_control == "policy" and self.sublane_model:
            arguments += ["--lateral-resolution", f"{self.world.lateral_resolution_m:g}"]
        elif self.world.lane_change_duration_s > 0.0:
            arguments += ["--lanechange.duration", f"{self.world.lane_change_duration_s:g}"]
        return arguments

    def start(self) -> None:
        if HighwaySimulation._active is not None:
            raise RuntimeError(
                "a SUMO simulation is already running in this process (libsumo holds one per "
                "process): close it first, or run parallel simulations in worker processes"
            )
        import libsumo

        from enead.utils.sumo import sumo_binary, use_wheel_sumo_home

        use_wheel_sumo_home()
        self._tmp = tempfile.TemporaryDirectory(prefix="enead-sumo-")
        additional = Path(self._tmp.name) / "vtypes.add.xml"
        additional.write_text(self._additional_xml())
        arguments = self._arguments(additional)
        preflight(arguments, [additional])
        try:
            libsumo.start([str(sumo_binary("sumo")), *arguments])
        except Exception as error:  # libsumo's TraCIException / FatalTraCIError
            self._cleanup_tmp()
            raise SumoStartError(f"SUMO failed to start: {error}") from None
        HighwaySimulation._active = self
        self.libsumo = libsumo
        try:
            self._setup()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        if HighwaySimulation._active is self and self.libsumo is not None:
            try:
                self.libsumo.close()
            finally:
                HighwaySimulation._active = None
                self.libsumo = None
        self._cleanup_tmp()

    def _cleanup_tmp(self) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    # -- set-up -----------------------------------------------------------------------------
    def _additional_xml(self) -> str:
        length, width, height = EGO_SIZE_M
        ego = vtype_xml(
            EGO_ID,
            self.energy,
            length=length,
            width=width,
            height=height,
            vClass="passenger",
            maxSpeedLat=f"{EGO_MAX_SPEED_LAT_MPS:g}",
            color="1,0,0",
        )
        bases = []
        for name, vehicle in self.world.classes.items():
            bases.append(
                f'<vType id="base_{name}" vClass="{vehicle.vclass}" length="{vehicle.length_m}" '
                f'width="{vehicle.width_m}" height="{vehicle.height_m}" '
                f'accel="{vehicle.accel_mps2}" decel="{vehicle.decel_mps2}" '
                f'maxSpeed="{vehicle.max_speed_mps}"/>'
            )
        return "\n".join(
            [
                "<additional>",
                ego,
                *bases,
                f'<route id="{ROUTE_ID}" edges="{EDGE_ID}"/>',
                "</additional>",
            ]
        )

    def _setup(self) -> None:
        sumo = self.libsumo
        scenario, world = self.scenario, self.world
        sumo.edge.setMaxSpeed(EDGE_ID, scenario.speed_limit_mps)
        self._create_driver_types()
        self._populate()
        steps = round(world.warmup_s / world.step_s)
        for _ in range(steps):
            self.step()
        self.window.measured.clear()  # the clip's density is measured from its first frame
        self.time_s = 0.0
        if self.ego_control == "policy":
            # SUMO drives the ego safely while traffic settles; from t = 0 the policy alone
            # decides its speed (no safety checks: its collisions are its own)
            sumo.vehicle.setSpeedMode(EGO_ID, 0)
        self._subscribe()

    def _create_driver_types(self) -> None:
        """``types_per_class`` driver types per class: sizes, headways, imperfection, speed."""
        sumo, world, rng = self.libsumo, self.world, self.rng
        drivers = world.drivers
        factors = world.conditions.speed_factor.get(self.scenario.condition, [1.0, 1.0, 1.0])
        weather = factors[self.scenario.severity - 1] if self.scenario.severity > 0 else 1.0
        for name, vehicle in world.classes.items():
            types = []
            for k in range(drivers.types_per_class):
                type_id = f"{name}_{k}"
                sumo.vehicletype.copy(f"base_{name}", type_id)
                size = []
                for mean in (vehicle.length_m, vehicle.width_m, vehicle.height_m):
                    z = float(np.clip(rng.standard_normal(), -2.0, 2.0))
                    size.append(mean * (1.0 + vehicle.size_spread * z))
                sumo.vehicletype.setLength(type_id, size[0])
                sumo.vehicletype.setWidth(type_id, size[1])
                sumo.vehicletype.setHeight(type_id, size[2])
                sumo.vehicletype.setTau(type_id, float(rng.uniform(*drivers.tau_s)))
                sumo.vehicletype.setImperfection(type_id, float(rng.uniform(*drivers.sigma)))
                min_gap = float(rng.uniform(*drivers.min_gap_m))
                sumo.vehicletype.setMinGap(type_id, min_gap)
                sumo.vehicletype.setSpeedFactor(type_id, vehicle.speed_factor * weather)
                sumo.vehicletype.setSpeedDeviation(type_id, drivers.speed_deviation)
                types.append(
                    _VehicleType(
                        type_id, CLASS_INDEX[name], tuple(size), vehicle.max_speed_mps, min_gap
                    )
                )
            self._types[name] = types
        self._class_names = list(world.classes)
        self.window.start_queue(
            sum(c.share * c.length_m for c in world.classes.values()),
            float(np.mean(drivers.min_gap_m)),
            float(np.mean(drivers.tau_s)),
        )
        shares = np.array([world.classes[n].share for n in self._class_names])
        self._class_shares = shares / shares.sum()

    def draw_type(self) -> _VehicleType:
        name = self._class_names[int(self.rng.choice(len(self._class_names), p=self._class_shares))]
        types = self._types[name]
        return types[int(self.rng.integers(len(types)))]

    def add(self, lane: int, position_m: float, vehicle_type: _VehicleType | None = None) -> None:
        """Insert a vehicle; SUMO picks the fastest speed that is safe there ("max")."""
        vehicle_type = vehicle_type or self.draw_type()
        vehicle_id = f"v{self._next_id}"
        self._next_id += 1
        self.libsumo.vehicle.add(
            vehicle_id,
            ROUTE_ID,
            typeID=vehicle_type.name,
            depart="now",
            departLane=str(lane),
            departPos=f"{position_m:.2f}",
            departSpeed="max",
        )
        self.vehicles[vehicle_id] = vehicle_type

    def _populate(self) -> None:
        """Fill the window at the scenario's density, front to back, then insert the ego."""
        world, scenario = self.world, self.scenario
        start = world.road.start_position_m
        half = world.window.half_length_m
        ego_lane = scenario.lanes // 2
        slots = []
        per_lane = self.window.target_per_lane
        for lane in range(scenario.lanes):
            count = int(round(per_lane)) - (1 if lane == ego_lane else 0)
            # one vehicle per stratum of the window, jittered within it
            edges = np.linspace(start - half, start + half, count + 1)
            for low, high in zip(edges, edges[1:], strict=False):
                position = self.rng.uniform(low + 0.25 * (high - low), high - 0.25 * (high - low))
                if lane == ego_lane and abs(position - start) < 15.0:
                    position = start + np.copysign(15.0, position - start)
                slots.append((position, lane))
        sumo = self.libsumo
        sumo.vehicle.add(
            EGO_ID,
            ROUTE_ID,
            typeID=EGO_ID,
            depart="now",
            departLane=str(ego_lane),
            departPos=f"{start:.2f}",
            departSpeed="max",
        )
        # front to back, so that each vehicle is inserted behind its leader at a safe speed
        for position, lane in sorted(slots, reverse=True):
            self.add(lane, position)
        sumo.simulationStep()
        if EGO_ID not in sumo.vehicle.getIDList():
            raise SumoStartError("SUMO could not insert the ego vehicle")
        self.window.drop_pending(self)
        if self.ego_control == "policy":
            sumo.vehicle.setLaneChangeMode(EGO_ID, 0)  # the ego keeps its lane until driven

    def _subscribe(self) -> None:
        from libsumo import constants as tc

        sumo = self.libsumo
        longest = max((c.length_m * 1.2 for c in self.world.classes.values()), default=20.0)
        self._variables = [tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED, tc.VAR_SPEED_LAT]
        sumo.vehicle.subscribeContext(
            EGO_ID,
            tc.CMD_GET_VEHICLE_VARIABLE,
            self.world.sensor.range_m + longest,
            self._variables,
        )
        sumo.vehicle.subscribe(
            EGO_ID,
            [
                tc.VAR_POSITION,
                tc.VAR_ANGLE,
                tc.VAR_SPEED,
                tc.VAR_ACCELERATION,
                tc.VAR_LANE_INDEX,
                tc.VAR_LANEPOSITION_LAT,
                tc.VAR_LANEPOSITION,
            ],
        )
        self._tc = tc

    # -- stepping ---------------------------------------------------------------------------
    def step(self) -> None:
        self.libsumo.simulationStep()
        self._steps += 1
        self.time_s += self.world.step_s
        if self._steps % self._control_every == 0:
            self.window.maintain(self)

    def apply_ego_control(
        self,
        accel_mps2: float,
        lateral_speed_mps: float = 0.0,
        *,
        lateral_target_m: float | None = None,
    ) -> None:
        """Policy mode: the ego's acceleration and lateral motion for the next step.

        The lateral command moves a persistent lateral target (metres from the centre of lane
        0, kept on the road), or ``lateral_target_m`` sets it; SUMO's sublane model moves the
        ego towards it at up to its maxSpeedLat, so small per-step commands add up instead
        of being lost.
        """
        if self.ego_control != "policy":
            raise RuntimeError("apply_ego_control needs ego_control='policy'")
        sumo, dt = self.libsumo, self.world.step_s
        speed = sumo.vehicle.getSpeed(EGO_ID)
        sumo.vehicle.setSpeed(EGO_ID, max(0.0, speed + accel_mps2 * dt))
        width = self.world.road.lane_width_m
        current = sumo.vehicle.getLaneIndex(EGO_ID) * width + sumo.vehicle.getLateralLanePosition(
            EGO_ID
        )
        if lateral_target_m is not None:
            self._lateral_target = float(lateral_target_m)
        elif self._lateral_target is None:
            self._lateral_target = current
        moved_m = self._lateral_target + lateral_speed_mps * dt
        self._lateral_target = float(clamp(moved_m, 0.0, (self.scenario.lanes - 1) * width))
        if abs(self._lateral_target - current) > 1e-3:
            sumo.vehicle.changeSublane(EGO_ID, self._lateral_target - current)

    @property
    def measured_density(self) -> list[float]:
        """Densities (veh/km/lane) measured around the ego at each control period."""
        return list(self.window.measured)

    def min_gap_m(self, track: int) -> float:
        """The minGap of vehicle ``track`` (a neighbour's track id): the gap below which
        SUMO's default rule registers a collision when it follows."""
        return self.vehicles[f"v{track}"].min_gap_m

    def ego_collided(self) -> bool:
        return EGO_ID in self.libsumo.simulation.getCollidingVehiclesIDList()

    def ego_collision(self) -> dict[str, Any] | None:
        """SUMO's record of the ego's collision in the last step: whether the ego was the
        collider (it hit the other) or the victim, SUMO's type ("collision": one drove into
        the other's back; "frontal", "side", "swap"), the other vehicle's class and both
        speeds; None without one."""
        vehicle = self.libsumo.vehicle
        for c in self.libsumo.simulation.getCollisions():
            if EGO_ID not in (c.collider, c.victim):
                continue
            ego_hit = c.collider == EGO_ID
            other_type = c.victimType if ego_hit else c.colliderType
            gap = None
            if c.type == "collision":  # one behind the other: their bumper-to-bumper gap
                # (SUMO registers a collision below the follower's minGap, not only at contact)
                follower, leader = (c.collider, c.victim)
                gap = (
                    vehicle.getLanePosition(leader)
                    - vehicle.getLength(leader)
                    - vehicle.getLanePosition(follower)
                )
            return {
                "ego": "collider" if ego_hit else "victim",
                "type": c.type,
                "other_class": other_type.rsplit("_", 1)[0],  # types are <class>_<k>
                "ego_speed_mps": float(c.colliderSpeed if ego_hit else c.victimSpeed),
                "other_speed_mps": float(c.victimSpeed if ego_hit else c.colliderSpeed),
                "bumper_gap_m": None if gap is None else round(float(gap), 3),
            }
        return None

    def ego_state(self) -> EgoState:
        """The ego's state after the last step (read once per step)."""
        if self._ego_at != self._steps:
            self._ego, self._ego_at = self._read_ego_state(), self._steps
        return self._ego

    def _read_ego_state(self) -> EgoState:
        tc = self._tc
        values = self.libsumo.vehicle.getSubscriptionResults(EGO_ID)
        heading = heading_rad(values[tc.VAR_ANGLE])
        front = values[tc.VAR_POSITION]
        half_length = EGO_SIZE_M[0] / 2.0
        return EgoState(
            xy=(
                front[0] - half_length * math.cos(heading),
                front[1] - half_length * math.sin(heading),
            ),
            heading_rad=heading,
            speed_mps=values[tc.VAR_SPEED],
            accel_mps2=values[tc.VAR_ACCELERATION],
            lane=values[tc.VAR_LANE_INDEX],
            lateral_offset_m=values[tc.VAR_LANEPOSITION_LAT],
            road_position_m=values[tc.VAR_LANEPOSITION],
        )

    def neighbours(self) -> Neighbours:
        """The vehicles within the sensor's range (plus a margin for long vehicles), read
        once per step."""
        if self._neighbours_at != self._steps:
            self._neighbours, self._neighbours_at = self._read_neighbours(), self._steps
        return self._neighbours

    def _read_neighbours(self) -> Neighbours:
        tc, types = self._tc, self.vehicles
        results = self.libsumo.vehicle.getContextSubscriptionResults(EGO_ID)
        ids = [v for v in results if v != EGO_ID and v in types]
        values = [results[v] for v in ids]
        kinds = [types[v] for v in ids]
        n = len(ids)
        return Neighbours(
            np.array([int(v[1:]) for v in ids], dtype=np.int64),
            np.array([k.vehicle_class for k in kinds], dtype=np.int8),
            np.array([k.size_lwh for k in kinds], dtype=np.float64).reshape(n, 3),
            np.array([x[tc.VAR_POSITION] for x in values], dtype=np.float64).reshape(n, 2),
            _heading(np.array([x[tc.VAR_ANGLE] for x in values], dtype=np.float64)),
            np.array([x[tc.VAR_SPEED] for x in values], dtype=np.float64),
            np.array([x[tc.VAR_SPEED_LAT] for x in values], dtype=np.float64),
        )

    def battery_energy_wh(self) -> tuple[float, float]:
        """SUMO's own battery totals for the ego: (consumed, regenerated) in Wh."""
        read = self.libsumo.vehicle.getParameter
        consumed = float(read(EGO_ID, "device.battery.totalEnergyConsumed"))
        return consumed, float(read(EGO_ID, "device.battery.totalEnergyRegenerated"))
