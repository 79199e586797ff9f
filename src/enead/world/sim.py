"""One scenario in SUMO (through libsumo, in this process) at 20 Hz.

Traffic is simulated in a window around the ego (``world.window``): vehicles beyond it are
removed and missing ones inserted at its ends, out of the sensor's sight, so the density
measured around the ego is the scenario's and stays so over the clip, at a cost that does not
grow with the road. libsumo holds one simulation per process: this class refuses a second
one, and closes libsumo on every exit path so the next one can start.
"""

from __future__ import annotations

import logging
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from enead.config.schemas import VehicleEnergyParams
from enead.energy.sumo import vtype_xml
from enead.world.config import VEHICLE_CLASSES, WorldConfig
from enead.world.network import EDGE_ID, SumoStartError, network_path, preflight
from enead.world.scenario import ScenarioSpec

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


@dataclass
class _Window:
    target_per_lane: float
    measured: list[float] = field(default_factory=list)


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
        self._vehicles: dict[str, _VehicleType] = {}  # id -> type, of the vehicles we inserted
        self._next_id = 0
        self.refused_insertions = 0  # vehicles SUMO could not insert safely
        self._held: set[str] = set()  # vehicles held at the queue speed
        self._lateral_target: float | None = None  # policy mode
        self._steps = 0
        self._control_every = max(1, round(world.window.control_period_s / world.step_s))
        half = world.window.half_length_m
        self._window = _Window(scenario.density_veh_per_km_lane * 2.0 * half / 1000.0)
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
        self._window.measured.clear()  # the clip's density is measured from its first frame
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
        # The queue speed starts at the car-following equilibrium of the scenario's density,
        # spacing = length + gap + v tau (see _hold_queue).
        mean = lambda attr: sum(c.share * getattr(c, attr) for c in world.classes.values())  # noqa: E731
        spacing = 1000.0 / self.scenario.density_veh_per_km_lane
        headway = float(np.mean(drivers.tau_s))
        self._queue_speed = max(
            2.0, (spacing - mean("length_m") - float(np.mean(drivers.min_gap_m))) / headway
        )
        shares = np.array([world.classes[n].share for n in self._class_names])
        self._class_shares = shares / shares.sum()

    def _draw_type(self) -> _VehicleType:
        name = self._class_names[int(self.rng.choice(len(self._class_names), p=self._class_shares))]
        types = self._types[name]
        return types[int(self.rng.integers(len(types)))]

    def _add(self, lane: int, position_m: float, vehicle_type: _VehicleType | None = None) -> None:
        """Insert a vehicle; SUMO picks the fastest speed that is safe there ("max")."""
        vehicle_type = vehicle_type or self._draw_type()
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
        self._vehicles[vehicle_id] = vehicle_type

    def _populate(self) -> None:
        """Fill the window at the scenario's density, front to back, then insert the ego."""
        world, scenario = self.world, self.scenario
        start = world.road.start_position_m
        half = world.window.half_length_m
        ego_lane = scenario.lanes // 2
        slots = []
        per_lane = self._window.target_per_lane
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
            self._add(lane, position)
        sumo.simulationStep()
        if EGO_ID not in sumo.vehicle.getIDList():
            raise SumoStartError("SUMO could not insert the ego vehicle")
        self._drop_pending()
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

    # -- the window controller --------------------------------------------------------------
    def _drop_pending(self) -> None:
        sumo = self.libsumo
        pending = sumo.simulation.getPendingVehicles()
        self.refused_insertions += len(pending)
        for vehicle_id in pending:
            sumo.vehicle.remove(vehicle_id)
            self._vehicles.pop(vehicle_id, None)

    def _maintain_window(self) -> None:
        """Measure the density around the ego; remove far vehicles; fill the lanes that lack."""
        sumo, world = self.libsumo, self.world
        self._drop_pending()
        half, clearance = world.window.half_length_m, world.window.spawn_clearance_m
        ego_s = sumo.vehicle.getLanePosition(EGO_ID)
        lanes = self.scenario.lanes
        on_lane: list[list[float]] = [[] for _ in range(lanes)]
        ids, positions = [], []
        for vehicle_id in sumo.vehicle.getIDList():
            if vehicle_id == EGO_ID:
                continue
            s = sumo.vehicle.getLanePosition(vehicle_id)
            if abs(s - ego_s) > half:
                sumo.vehicle.remove(vehicle_id)
                self._vehicles.pop(vehicle_id, None)
                self._held.discard(vehicle_id)
                continue
            on_lane[sumo.vehicle.getLaneIndex(vehicle_id)].append(s)
            ids.append(vehicle_id)
            positions.append(s)
        count = len(ids) + 1  # the ego is traffic too
        density = count / (2.0 * half / 1000.0) / lanes
        self._window.measured.append(density)
        self._hold_queue(ids, positions, ego_s + half - world.window.queue_zone_m, density)
        # fill the lanes that lack most, until the window holds the target count
        target = self._window.target_per_lane
        ego_lane = sumo.vehicle.getLaneIndex(EGO_ID)
        lack = np.array([target - len(on_lane[lane]) - (lane == ego_lane) for lane in range(lanes)])
        for _ in range(int(round(target * lanes - count))):
            lane = int(np.argmax(lack))
            vehicle_type = self._draw_type()
            spot = self._spawn_spot(
                sorted(on_lane[lane]),
                ego_s,
                half,
                clearance,
                2.0 * (vehicle_type.size_lwh[0] + 3.0),
            )
            lack[lane] -= 1.0
            if spot is not None:
                self._add(lane, spot, vehicle_type)
                on_lane[lane].append(spot)

    def _hold_queue(
        self, ids: list[str], positions: list[float], front: float, density: float
    ) -> None:
        """Stand in for downstream congestion when the window is below its density.

        Above capacity, real traffic is dense because something downstream holds it back.
        Vehicles in the window's front zone are held at a queue speed that a slow integral
        controller lowers while the density around the ego is below target and raises again
        when it is above; at free-flow densities the speed climbs to the limit and nothing
        is held.
        """
        sumo, limit = self.libsumo, self.scenario.speed_limit_mps
        error = (self.scenario.density_veh_per_km_lane - density) / (
            self.scenario.density_veh_per_km_lane
        )
        self._queue_speed = float(
            np.clip(self._queue_speed * (1.0 - 0.15 * error), 1.0, 1.2 * limit)
        )
        held = self._queue_speed < limit
        for vehicle_id, s in zip(ids, positions, strict=True):
            if held and s > front:
                sumo.vehicle.setMaxSpeed(vehicle_id, self._queue_speed)
                self._held.add(vehicle_id)
            elif vehicle_id in self._held:
                sumo.vehicle.setMaxSpeed(vehicle_id, self._vehicles[vehicle_id].max_speed)
                self._held.discard(vehicle_id)

    def _spawn_spot(
        self, positions: list[float], ego_s: float, half: float, clearance: float, min_gap: float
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

    # -- stepping ---------------------------------------------------------------------------
    def step(self) -> None:
        self.libsumo.simulationStep()
        self._steps += 1
        self.time_s += self.world.step_s
        if self._steps % self._control_every == 0:
            self._maintain_window()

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
        self._lateral_target = float(
            np.clip(
                self._lateral_target + lateral_speed_mps * dt,
                0.0,
                (self.scenario.lanes - 1) * width,
            )
        )
        if abs(self._lateral_target - current) > 1e-3:
            sumo.vehicle.changeSublane(EGO_ID, self._lateral_target - current)

    @property
    def measured_density(self) -> list[float]:
        """Densities (veh/km/lane) measured around the ego at each control period."""
        return list(self._window.measured)

    def min_gap_m(self, track: int) -> float:
        """The minGap of vehicle ``track`` (a neighbour's track id): the gap below which
        SUMO's default rule registers a collision when it follows."""
        return self._vehicles[f"v{track}"].min_gap_m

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
        tc = self._tc
        values = self.libsumo.vehicle.getSubscriptionResults(EGO_ID)
        heading = float(_heading(values[tc.VAR_ANGLE]))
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
        """The vehicles within the sensor's range (plus a margin for long vehicles)."""
        tc = self._tc
        results = self.libsumo.vehicle.getContextSubscriptionResults(EGO_ID)
        ids = [v for v in results if v != EGO_ID and v in self._vehicles]
        n = len(ids)
        front = np.empty((n, 2))
        angle = np.empty(n)
        speed = np.empty(n)
        lateral = np.empty(n)
        track = np.empty(n, dtype=np.int64)
        vehicle_class = np.empty(n, dtype=np.int8)
        size = np.empty((n, 3))
        for i, vehicle_id in enumerate(ids):
            values = results[vehicle_id]
            front[i] = values[tc.VAR_POSITION]
            angle[i] = values[tc.VAR_ANGLE]
            speed[i] = values[tc.VAR_SPEED]
            lateral[i] = values[tc.VAR_SPEED_LAT]
            vehicle_type = self._vehicles[vehicle_id]
            track[i] = int(vehicle_id[1:])
            vehicle_class[i] = vehicle_type.vehicle_class
            size[i] = vehicle_type.size_lwh
        return Neighbours(track, vehicle_class, size, front, _heading(angle), speed, lateral)

    def battery_energy_wh(self) -> tuple[float, float]:
        """SUMO's own battery totals for the ego: (consumed, regenerated) in Wh."""
        sumo = self.libsumo
        consumed = float(sumo.vehicle.getParameter(EGO_ID, "device.battery.totalEnergyConsumed"))
        regenerated = float(
            sumo.vehicle.getParameter(EGO_ID, "device.battery.totalEnergyRegenerated")
        )
        return consumed, regenerated
