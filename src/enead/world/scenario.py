"""Scenarios: what a clip of the traffic world is, drawn deterministically from the seed."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

import numpy as np

from enead.config.schemas import spec
from enead.utils.run import stream_seed
from enead.world.config import CONDITIONS, DENSITY_BANDS, WorldConfig, density_band


@dataclass(frozen=True)
class ScenarioSpec:
    """One clip: road, traffic and conditions. Its key names its cached file."""

    index: int
    seed: int
    lanes: int
    speed_limit_mps: float
    density_veh_per_km_lane: float
    condition: str
    severity: int  # 1-3; 0 for clear weather
    duration_s: float
    split: str = "train"

    def __post_init__(self) -> None:
        if self.condition not in CONDITIONS:
            raise ValueError(
                f"condition {self.condition!r} is unknown; allowed: {list(CONDITIONS)}"
            )
        allowed = (0,) if self.condition == "clear" else (1, 2, 3)
        if self.severity not in allowed:
            raise ValueError(f"severity {self.severity} for {self.condition!r}: allowed {allowed}")
        if self.lanes < 2:
            raise ValueError(f"lanes = {self.lanes}: a highway needs at least 2 lanes")
        if not self.density_veh_per_km_lane > 0.0:
            raise ValueError(f"density {self.density_veh_per_km_lane} veh/km/lane: must be > 0")
        if not self.duration_s > 0.0:
            raise ValueError(f"duration_s = {self.duration_s}: a clip must last more than 0 s")
        if self.split not in ("train", "test"):
            raise ValueError(f"split {self.split!r}: 'train' or 'test'")

    @property
    def density_band(self) -> str:
        return density_band(self.density_veh_per_km_lane)

    def key(self, world_fingerprint: str) -> str:
        fields = asdict(self)
        fields.pop("split")  # the same clip may sit on either side of another split
        payload = json.dumps({"world": world_fingerprint, **fields}, sort_keys=True)
        return hashlib.sha256(payload.encode()).hexdigest()[:16]


@dataclass
class ScenarioSetSettings:
    """How many clips of which kinds a dataset holds."""

    count: int = spec(640, help="number of scenarios", min=1, max=100000)
    duration_s: float = spec(
        20.0, help="clip length T (20 Hz frames)", unit="s", exclusive_min=0.0, max=3600.0
    )
    bands: list[str] = spec(
        list(DENSITY_BANDS), help="density bands, drawn in turn", choices=list(DENSITY_BANDS)
    )
    test_fraction: float = spec(
        0.2, help="share of scenarios in the test split (4:1)", min=0.0, exclusive_max=1.0
    )
    test_duration_s: float | None = spec(
        None,
        help="length of the test split's scenarios; null = duration_s. Longer test routes "
        "measure driving energy with less of the start's kinetic energy in it, while "
        "training routes stay short (the scenes are the same draws: only their length "
        "changes)",
        unit="s",
        exclusive_min=0.0,
        max=3600.0,
    )

    def __post_init__(self) -> None:
        if not self.bands:
            raise ValueError("bands is empty: name at least one of " + ", ".join(DENSITY_BANDS))


def draw_condition(world: WorldConfig, rng: np.random.Generator) -> tuple[str, int]:
    names = [c for c in CONDITIONS if world.conditions.probabilities.get(c, 0.0) > 0.0]
    weights = np.array([world.conditions.probabilities[c] for c in names])
    condition = names[int(rng.choice(len(names), p=weights / weights.sum()))]
    if condition == "clear":
        return condition, 0
    severity = 1 + int(rng.choice(3, p=np.asarray(world.conditions.severity_probabilities)))
    return condition, severity


def split_by_scenario(specs: list[ScenarioSpec], test_fraction: float, seed: int) -> list[str]:
    """'train' or 'test' per scenario, stratified by (condition, density band).

    Within each stratum scenarios are shuffled by the seed and every k-th goes to the test
    split, so both sides see every kind of scenario and no clip is on both sides.
    """
    rng = np.random.default_rng(stream_seed(seed, "scenarios", "split"))
    order = sorted(
        range(len(specs)), key=lambda i: (specs[i].condition, specs[i].density_band, rng.random())
    )
    splits = ["train"] * len(specs)
    for rank, index in enumerate(order):
        if int((rank + 1) * test_fraction) > int(rank * test_fraction):
            splits[index] = "test"
    return splits


def draw_scenarios(
    world: WorldConfig, settings: ScenarioSetSettings, seed: int
) -> list[ScenarioSpec]:
    """The dataset's scenarios: a function of the world config, the settings and the seed."""
    drawn = []
    for index in range(settings.count):
        rng = np.random.default_rng(stream_seed(seed, "scenarios", index))
        band = settings.bands[index % len(settings.bands)]
        low, high = world.density_bands[band]
        condition, severity = draw_condition(world, rng)
        drawn.append(
            ScenarioSpec(
                index=index,
                seed=int(rng.integers(0, 2**31 - 1)),
                lanes=int(rng.choice(world.road.lanes)),
                speed_limit_mps=float(rng.choice(world.road.speed_limits_mps)),
                density_veh_per_km_lane=round(float(rng.uniform(low, high)), 3),
                condition=condition,
                severity=severity,
                duration_s=settings.duration_s,
            )
        )
    splits = split_by_scenario(drawn, settings.test_fraction, seed)
    test_s = settings.test_duration_s or settings.duration_s
    return [
        ScenarioSpec(
            **{
                **asdict(s),
                "split": split,
                "duration_s": test_s if split == "test" else s.duration_s,
            }
        )
        for s, split in zip(drawn, splits, strict=True)
    ]
