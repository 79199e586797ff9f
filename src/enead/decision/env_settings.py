"""The driving environment's settings: the action's scales, the routes, what the policy
sees (``perception``), the reward and the simulator (schemas, validated by ``spec()``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from enead.config.schemas import spec
from enead.decision.reward import RewardSettings
from enead.perception.tracking import TrackingSettings
from enead.world.kinematic_ego import LATERAL_MODELS
from enead.world.scenario import ScenarioSetSettings

BACKENDS = ("sumo", "highway")
LANE_DECISIONS = ("left", "keep", "right")
LEFT, KEEP, RIGHT = range(3)
PERCEPTION_MODES = ("emulated", "ground_truth")


ASSIGNMENTS = ("level", "predicted", "draw")
_A6 = [  # EneAD's answers at A6 = 0.74 for levels 1-4, from the full tuning sweep (docs/tuning.md)
    {"model": "bevfusion_e", "skip": 9, "interpolation": "linear"},
    {"model": "bevfusion_e", "skip": 3, "interpolation": "linear"},
    {"model": "bevfusion_e", "skip": 0, "interpolation": "linear"},
    {"model": "bevfusion_e", "skip": 0, "interpolation": "linear"},
]


@dataclass
class PerceptionSettings:
    mode: str = spec("emulated", help="what the policy sees", choices=list(PERCEPTION_MODES))
    assignment: str = spec(
        "level",
        help="which configuration a route runs: `level` = its true difficulty level's "
        "(the Oracle's loop), `predicted` = the level a level source (EneAD's classifier in "
        "the loop, enead.pipeline) predicts while driving, `draw` = one of `configurations` "
        "per episode (one entry: a fixed configuration)",
        choices=list(ASSIGNMENTS),
    )
    by_level: list[dict[str, Any]] = spec(
        _A6,
        help="configuration of difficulty level 1, 2, ..., k (k = the list's length); "
        "default: EneAD's A6 answers from the tuning sweep",
    )
    dictionary: str | None = spec(
        None, help="a tuning sweep's dictionary.yaml: its answers at `requirement` replace by_level"
    )
    requirement: float = spec(
        0.74, help="the accuracy requirement read from `dictionary` (A6)", min=0.0, max=1.0
    )
    dataset: ScenarioSetSettings = spec(
        ScenarioSetSettings(),
        help="the scenario dataset the difficulty levels are cut from when levels.file is "
        "null (as +experiment=scenarios builds it; cached)",
    )
    dataset_seed: int = spec(0, help="the seed that dataset was built with", min=0)
    configurations: list[dict[str, Any]] = spec(
        _A6[:3],
        help="assignment `draw`: each episode draws one of these (test routes cycle through them)",
    )
    score_threshold: float = spec(
        0.3, help="detections scoring below this are dropped", min=0.0, max=1.0
    )
    score_nds: bool = spec(
        False,
        help="score the perceived boxes of every frame against the truth: vehicle NDS per "
        "episode by the devkit's algorithm (does the configuration meet its requirement in "
        "the loop?); occlusion is then computed on skipped frames too",
    )
    min_dwell_s: float = spec(
        0.0,
        help="assignment `predicted`: a new level takes over only this long after the last "
        "switch (against rapid switching; 0 = at once)",
        unit="s",
        min=0.0,
    )
    tracking: TrackingSettings = spec(
        TrackingSettings(),
        help="object permanence: detections linked into tracks that coast through misses "
        "(enead.perception.tracking); coast_s = 0 shows each frame's detections as they are",
    )

    def __post_init__(self) -> None:
        if not self.configurations:
            raise ValueError("perception.configurations is empty: give at least one")
        if not self.by_level:
            raise ValueError("perception.by_level is empty: give one configuration per level")


@dataclass
class EnvSettings:
    backend: str = spec("sumo", help="simulator", choices=list(BACKENDS))
    decision_period_s: float = spec(
        0.1,
        help="one action per this (AUTO's interval; perception still runs at 20 Hz, and "
        "gamma 0.9 then looks about 1 s ahead)",
        unit="s",
        exclusive_min=0.0,
        max=2.0,
    )
    routes: ScenarioSetSettings = spec(
        ScenarioSetSettings(count=55, duration_s=40.0),
        help="the routes (weather x density), split train/test 4:1 (paper: 55 routes)",
    )
    route_seed: int = spec(0, help="seed the routes are drawn from (fixed test routes)", min=0)
    perception: PerceptionSettings = spec(PerceptionSettings(), help="what the policy sees")
    accel_scale_mps2: float = spec(
        3.0, help="acceleration at params = +-1", unit="m/s^2", exclusive_min=0.0, max=10.0
    )
    steer_offset_m: float = spec(
        0.5, help="lateral offset from the target lane centre at steering = +-1", unit="m", min=0
    )
    settle_m: float = spec(
        0.4, help="a new lane change needs the ego this close to its target", unit="m", min=0
    )
    hard_brake_mps2: float = spec(
        2.0, help="braking harder than this opens an impact window", unit="m/s^2", min=0.0
    )
    impact_window_s: float = spec(
        2.0, help="how long the rear vehicle is watched after an event", unit="s", min=0.0
    )
    reward: RewardSettings = spec(RewardSettings(), help="the hybrid reward")
    window_half_length_m: float = spec(
        150.0,
        help="traffic simulated within +-this of the ego (3x the sensor range; the "
        "world's 300 m doubles SUMO's cost at high density)",
        unit="m",
        min=100.0,
    )
    lateral_model: str = spec(
        "sublane",
        help="how the sumo backend moves the ego sideways: `sublane` = SUMO's sublane model "
        "(SL2015, the traffic too); `kinematic` = SUMO without it (LC2013, as the scenario "
        "clips run) and the ego moved by SL2015's rule in EneAD, contact from the footprints: "
        "4-8x cheaper SUMO steps (enead.world.kinematic_ego, docs/world.md)",
        choices=list(LATERAL_MODELS),
    )
    sublane_m: float | None = spec(
        None,
        help="SUMO's sublane resolution for the policy-driven ego; null = one sublane per "
        "lane (lateral motion stays continuous; 1.8x faster than 0.4 m)",
        unit="m",
        exclusive_min=0.0,
    )
