"""Schema of the traffic world (config group ``world``): road, traffic, classes, conditions.

Numbers come with their sources in conf/world/highway.yaml; here they are typed and bounded.
"""

from __future__ import annotations

from dataclasses import dataclass

from enead.config.schemas import spec

# The paper's density bands in veh/km/lane: low < 10, medium 10-30, high > 30.
DENSITY_BANDS = ("low", "medium", "high")
CONDITIONS = ("clear", "rain", "fog", "snow", "night")
VEHICLE_CLASSES = ("car", "truck", "bus")
SEVERITIES = (1, 2, 3)


def density_band(density_veh_per_km_lane: float) -> str:
    """The paper's band of a density (veh/km/lane)."""
    if density_veh_per_km_lane < 10.0:
        return "low"
    if density_veh_per_km_lane <= 30.0:
        return "medium"
    return "high"


@dataclass
class RoadConfig:
    """The highway: plain XML in the package, built with netconvert at run time."""

    lanes: list[int] = spec([3, 4], help="lane counts scenarios are drawn from", min=2, max=6)
    lane_width_m: float = spec(3.75, help="lane width", unit="m", min=2.5, max=5.0)
    speed_limits_mps: list[float] = spec(
        [27.78, 30.56, 33.33],
        help="speed limits scenarios are drawn from",
        unit="m/s",
        exclusive_min=0.0,
        max=50.0,
    )
    start_position_m: float = spec(
        1000.0, help="where the ego starts along the road", unit="m", min=100.0
    )


@dataclass
class VehicleClass:
    """Sizes (nuScenes class means) and SUMO dynamics of one vehicle class."""

    share: float = spec(0.8, help="share of the traffic", min=0.0, max=1.0)
    length_m: float = spec(4.6, help="mean length", unit="m", exclusive_min=0.0, max=25.0)
    width_m: float = spec(1.95, help="mean width", unit="m", exclusive_min=0.0, max=4.0)
    height_m: float = spec(1.72, help="mean height", unit="m", exclusive_min=0.0, max=5.0)
    size_spread: float = spec(0.05, help="relative std of each size dimension", min=0.0, max=0.3)
    vclass: str = spec(
        "passenger",
        help="SUMO vehicle class",
        choices=["passenger", "truck", "bus", "coach", "trailer", "delivery"],
    )
    accel_mps2: float = spec(
        2.6, help="maximum acceleration", unit="m/s^2", exclusive_min=0.0, max=10.0
    )
    decel_mps2: float = spec(
        4.5, help="comfortable deceleration", unit="m/s^2", exclusive_min=0.0, max=10.0
    )
    speed_factor: float = spec(
        1.0, help="mean desired speed / speed limit", exclusive_min=0.0, max=2.0
    )
    max_speed_mps: float = spec(
        50.0, help="vehicle's own top speed", unit="m/s", exclusive_min=0.0, max=100.0
    )


@dataclass
class DriverConfig:
    """Heterogeneous drivers: each scenario draws ``types_per_class`` driver types per class."""

    types_per_class: int = spec(
        8, help="distinct driver/vehicle types per class and scenario", min=1, max=64
    )
    speed_deviation: float = spec(
        0.1, help="std of the per-vehicle speed factor (SUMO)", min=0.0, max=0.5
    )
    sigma: list[float] = spec(
        [0.2, 0.6], help="[low, high] of the Krauss driver imperfection", min=0.0, max=1.0
    )
    tau_s: list[float] = spec(
        [0.9, 1.6],
        help="[low, high] of the desired time headway",
        unit="s",
        exclusive_min=0.0,
        max=5.0,
    )
    min_gap_m: list[float] = spec(
        [2.0, 3.0], help="[low, high] of the standstill gap", unit="m", min=0.0, max=10.0
    )

    def __post_init__(self) -> None:
        for name in ("sigma", "tau_s", "min_gap_m"):
            interval = getattr(self, name)
            if len(interval) != 2 or interval[0] > interval[1]:
                raise ValueError(f"drivers.{name} = {list(interval)}: expected [low, high]")


@dataclass
class ConditionsConfig:
    """Weather and light of each scenario, and how drivers react to them."""

    probabilities: dict[str, float] = spec(
        {"clear": 0.4, "rain": 0.15, "fog": 0.15, "snow": 0.15, "night": 0.15},
        help="probability of each condition",
        min=0.0,
        max=1.0,
    )
    severity_probabilities: list[float] = spec(
        [1 / 3, 1 / 3, 1 / 3], help="probability of severity 1, 2, 3", min=0.0, max=1.0
    )
    speed_factor: dict[str, list[float]] = spec(
        {
            "clear": [1.0, 1.0, 1.0],
            "rain": [0.98, 0.95, 0.92],
            "fog": [0.95, 0.91, 0.88],
            "snow": [0.95, 0.9, 0.84],
            "night": [1.0, 0.99, 0.98],
        },
        help="drivers' desired-speed factor per condition at severity 1, 2, 3",
        exclusive_min=0.0,
        max=1.5,
    )

    def __post_init__(self) -> None:
        for table in ("probabilities", "speed_factor"):
            unknown = sorted(set(getattr(self, table)) - set(CONDITIONS))
            if unknown:
                raise ValueError(
                    f"conditions.{table}: unknown condition {unknown[0]!r}; allowed: "
                    f"{list(CONDITIONS)}"
                )
        if abs(sum(self.probabilities.values()) - 1.0) > 1e-6:
            raise ValueError(
                f"conditions.probabilities sum to {sum(self.probabilities.values())}, not 1"
            )
        if (
            len(self.severity_probabilities) != 3
            or abs(sum(self.severity_probabilities) - 1) > 1e-6
        ):
            raise ValueError("conditions.severity_probabilities: expected 3 values summing to 1")
        for name, factors in self.speed_factor.items():
            if len(factors) != 3:
                raise ValueError(
                    f"conditions.speed_factor.{name}: expected 3 values (severity 1-3)"
                )
        missing = sorted(set(self.probabilities) - set(self.speed_factor))
        if missing:
            raise ValueError(f"conditions.speed_factor has no entry for {missing}")


@dataclass
class WindowConfig:
    """The traffic simulated around the ego, kept at the scenario's density."""

    half_length_m: float = spec(
        300.0, help="traffic is kept within +-this of the ego", unit="m", min=100.0, max=5000.0
    )
    spawn_clearance_m: float = spec(
        80.0, help="no vehicle appears or vanishes closer to the ego", unit="m", min=0.0
    )
    control_period_s: float = spec(
        0.5,
        help="how often density is measured and restored",
        unit="s",
        exclusive_min=0.0,
        max=10.0,
    )
    queue_zone_m: float = spec(
        60.0,
        help="front part of the window held at the congested "
        "speed when the density is above capacity",
        unit="m",
        min=0.0,
    )

    def __post_init__(self) -> None:
        if self.spawn_clearance_m >= self.half_length_m:
            raise ValueError("window.spawn_clearance_m must be below window.half_length_m")
        if self.queue_zone_m > self.half_length_m - self.spawn_clearance_m:
            raise ValueError("window.queue_zone_m must fit between the clearance and the front")


@dataclass
class SensorConfig:
    range_m: float = spec(
        50.0,
        help="ground truth within this distance (nuScenes class range)",
        unit="m",
        exclusive_min=0.0,
        max=200.0,
    )
    height_m: float = spec(
        1.84, help="sensor origin above the ground (nuScenes LiDAR)", unit="m", min=0.0, max=5.0
    )
    occlusion_rays: int = spec(24, help="rays per box when measuring its occlusion", min=4, max=512)


@dataclass
class WorldConfig:
    step_s: float = spec(
        0.05,
        help="SUMO step length: 0.05 s = the 20 Hz sensor rate",
        unit="s",
        exclusive_min=0.0,
        max=1.0,
    )
    warmup_s: float = spec(
        20.0,
        help="simulated before a clip starts, to let traffic settle",
        unit="s",
        min=0.0,
        max=600.0,
    )
    lane_change_duration_s: float = spec(
        3.0, help="SUMO's continuous lane change duration", unit="s", min=0.0, max=10.0
    )
    lateral_resolution_m: float = spec(
        0.4, help="sublane resolution when a policy drives", unit="m", exclusive_min=0.0, max=2.0
    )
    collision_min_gap_factor: float | None = spec(
        0.0,
        help="SUMO's --collision.mingap-factor: a collision is registered once a follower's "
        "gap falls below this fraction of its minGap; 0 = only physical contact (the default: "
        "a collision is contact), null = SUMO's default (the whole minGap, 2.5 m for the ego)",
        min=0.0,
        max=1.0,
    )
    road: RoadConfig = spec(RoadConfig(), help="the highway")
    classes: dict[str, VehicleClass] = spec({}, help="vehicle classes (car, truck, bus)")
    drivers: DriverConfig = spec(DriverConfig(), help="driver heterogeneity")
    conditions: ConditionsConfig = spec(ConditionsConfig(), help="weather and light")
    window: WindowConfig = spec(WindowConfig(), help="traffic kept around the ego")
    sensor: SensorConfig = spec(SensorConfig(), help="ground-truth sensor")
    density_bands: dict[str, list[float]] = spec(
        {"low": [3.0, 9.5], "medium": [10.0, 30.0], "high": [30.5, 45.0]},
        help="[low, high] densities (veh/km/lane) drawn within each band",
        min=0.0,
        max=150.0,
    )

    def __post_init__(self) -> None:
        unknown = sorted(set(self.classes) - set(VEHICLE_CLASSES))
        if unknown:
            raise ValueError(
                f"classes: unknown vehicle class {unknown[0]!r}; allowed: {list(VEHICLE_CLASSES)}"
            )
        if self.classes and abs(sum(c.share for c in self.classes.values()) - 1.0) > 1e-6:
            raise ValueError("classes: the shares must sum to 1")
        unknown = sorted(set(self.density_bands) - set(DENSITY_BANDS))
        if unknown:
            raise ValueError(
                f"density_bands: unknown band {unknown[0]!r}; allowed: {list(DENSITY_BANDS)}"
            )
        for band, interval in self.density_bands.items():
            if len(interval) != 2:
                raise ValueError(f"density_bands.{band}: expected [low, high]")
            low, high = interval
            if low < 0.0:
                raise ValueError(f"density_bands.{band}: negative density {low} veh/km/lane")
            if not low <= high or density_band(low) != band or density_band(high) != band:
                raise ValueError(
                    f"density_bands.{band} = [{low}, {high}] is not inside the paper's {band} "
                    "band (low < 10, medium 10-30, high > 30 veh/km/lane)"
                )
