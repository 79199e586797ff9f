"""The parameterized-action driving environment (gymnasium API), on SUMO or highway-env.

Action: ``Dict(lane=Discrete(3), params=Box(-1, 1, (3, 2)))``: lane decision 0 = change
left, 1 = keep, 2 = change right; ``params[k]`` = (steering, velocity change) for decision
k. Steering offsets the lateral target from the target lane's centre by up to
``steer_offset_m``; the velocity change is an acceleration of up to ``accel_scale_mps2``
held over the decision period. A lane change is allowed when the target lane exists and the
ego has settled in its current target (``action_mask``; a masked choice is executed as keep
and reported in ``info["masked_action"]``).

Observation: ``Dict(observation=Box(25), action_mask=MultiBinary(3))``; the layout is in
enead.decision.observation. By default the six surrounding vehicles come from the perception
emulators running the route's configuration at 20 Hz (key frames, interpolated skipped
frames, detector errors, misses, ghosts; every number emulated), linked into tracks that
coast through short runs of misses (enead.perception.tracking); the configuration is the
route's difficulty level's (``perception.assignment``), or, with ``assignment: predicted``, the
level that a *level source* predicts while driving (``level_source=``, duck-typed:
``reset(route)``, ``due(time_s) -> bool``, ``classify(frame) -> level``, ``flops``; EneAD's
classifier in the loop is enead.pipeline.ClassifierLevelSource). A predicted level change
switches the configuration (a new detector stream whose first frame is a key frame; the
tracker carries on), at most once per ``perception.min_dwell_s``. ``perception.mode=
ground_truth`` switches to the simulator's truth. Reward and metrics always use the truth.

Per step ``info`` holds ``rewards`` (each term), ``executed_params`` (the parameters as
executed: the chosen slot holds the measured steering and acceleration, the other slots the
policy's), ``masked_action``, ``ttc_s`` and, on the last step of an episode, ``episode``
(its metrics, enead.decision.metrics).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from enead.config.schemas import spec
from enead.decision.metrics import EpisodeMetrics
from enead.decision.observation import (
    OBSERVATION_SIZE,
    front_ttc_s,
    observation_vector,
    surroundings,
)
from enead.decision.reward import RewardSettings, new_lane_traffic, reward_terms, total
from enead.perception.configuration import Configuration
from enead.perception.emulator import ground_truth
from enead.perception.nds import BOX_FIELDS, Boxes
from enead.perception.tracking import ObjectTracker, TrackingSettings
from enead.utils.run import stream_seed
from enead.world.clip import snapshot
from enead.world.scenario import ScenarioSetSettings, ScenarioSpec, draw_scenarios
from enead.world.sim import EGO_MIN_GAP_M

log = logging.getLogger(__name__)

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
    sublane_m: float | None = spec(
        None,
        help="SUMO's sublane resolution for the policy-driven ego; null = one sublane per "
        "lane (lateral motion stays continuous; 1.8x faster than 0.4 m)",
        unit="m",
        exclusive_min=0.0,
    )


@dataclass
class _Episode:
    route: ScenarioSpec
    configuration: Configuration | None
    target_lane: int
    accel_mps2: float = 0.0
    lateral_m: float = 0.0
    lane: int = 0
    steps: int = 0
    start_speed_mps: float = 0.0  # the route's kinetic energy at the start (Ene-D's steady form)
    impact_until_s: float = -math.inf
    track_speed: dict[int, float] = field(default_factory=dict)
    metrics: EpisodeMetrics | None = None
    # perception.score_nds: every frame's truth and perceived boxes (frame = index in episode)
    truth: list[Boxes] = field(default_factory=list)
    perceived: list[Boxes] = field(default_factory=list)

    def score(self, truth: Boxes, perceived: Boxes) -> None:
        frame = len(self.truth)
        for boxes, into in ((truth, self.truth), (perceived, self.perceived)):
            fields = {name: getattr(boxes, name) for name in BOX_FIELDS}
            fields["frame"] = np.full(len(boxes), frame, dtype=int)
            into.append(Boxes.trusted(**fields))

    def scored(self) -> tuple[Boxes, Boxes, int]:
        """(truth, perceived, frames) of the episode's frames so far."""
        return Boxes.concat(self.truth), Boxes.concat(self.perceived), len(self.truth)


class DrivingEnv(gym.Env):
    """Highway driving with parameterized actions; see the module docstring."""

    metadata = {"render_modes": []}
    reports_executed_params = True  # info["executed_params"]: a_{t+1} for EneAD's target

    def __init__(
        self,
        settings: EnvSettings | dict | None = None,
        *,
        split: str = "train",
        world=None,
        energy=None,
        zoo=None,
        device=None,
        cache_dir: str | Path | None = None,
        predictor=None,
        level_source=None,
        levels=None,
    ) -> None:
        from enead.config import validate_node

        if not isinstance(settings, EnvSettings):
            settings = validate_node(settings or {}, EnvSettings, "env")
        if split not in ("train", "test"):
            raise ValueError(f"split {split!r}: 'train' or 'test'")
        if None in (world, energy, zoo, device, cache_dir):  # gym.make(...) with defaults
            from enead.config import compose_groups

            cfg, shared = compose_groups("world", "energy", "perception", "device", "levels")
            world, energy = world or shared["world"], energy or shared["energy"]
            zoo, device = zoo or shared["perception"], device or shared["device"]
            levels = levels or shared["levels"]
            cache_dir = cache_dir or cfg.paths.cache_dir
        self.settings, self.split = settings, split
        self.world, self.energy, self.zoo, self.device = world, energy, zoo, device
        self.predictor = predictor
        self.cache_dir = Path(cache_dir)
        perception = settings.perception
        if perception.mode == "emulated" and perception.assignment == "predicted":
            if level_source is None:
                raise ValueError(
                    "perception.assignment = predicted needs a level source (level_source=, "
                    "for example enead.pipeline.ClassifierLevelSource); `level` uses the "
                    "true route levels"
                )
        predicted = perception.mode == "emulated" and perception.assignment == "predicted"
        self.level_source = level_source if predicted else None
        self.configurations = [
            Configuration.from_knobs(dict(c), zoo) for c in perception.configurations
        ]
        all_routes = draw_scenarios(world, settings.routes, settings.route_seed)
        # route index -> true level: picks the configuration under assignment `level` (and
        # is what `predicted` is scored against); with score_nds also known under `draw`, so
        # every framework's in-loop NDS splits by true level
        self.route_level: dict[int, int] = {}
        self.level_configurations: list[Configuration] = []  # levels 1..k
        if perception.mode == "emulated" and (
            perception.assignment in ("level", "predicted") or perception.score_nds
        ):
            by_level = perception.by_level
            if perception.dictionary:
                from enead.tuning.dictionary import configurations_by_level

                by_level = configurations_by_level(perception.dictionary, perception.requirement)
            self.level_configurations = [Configuration.from_knobs(dict(c), zoo) for c in by_level]
            self.levels = self._levels(levels, Path(cache_dir))
            if self.levels.count != len(by_level):
                raise ValueError(
                    f"the levels ({self.levels.path}) have {self.levels.count} difficulty levels "
                    f"but the configuration dictionary has {len(by_level)}: tune with the same "
                    "levels the env reads"
                )
            levels = [self.levels.level_of(route) for route in all_routes]
            self.route_level = {r.index: level for r, level in zip(all_routes, levels, strict=True)}
            source_levels = getattr(level_source, "levels", None)
            if self.level_source is not None and source_levels not in (None, len(by_level)):
                raise ValueError(
                    f"the level source predicts {source_levels} difficulty levels but the "
                    f"configuration dictionary has {len(by_level)}: train the classifier and "
                    "tune with the same number of levels"
                )
        self.routes = [r for r in all_routes if r.split == split]
        if not self.routes:
            raise ValueError(
                f"no {split} routes: routes.count = {settings.routes.count} with "
                f"test_fraction {settings.routes.test_fraction}"
            )
        self.frames_per_step = max(1, round(settings.decision_period_s / world.step_s))
        self.period_s = self.frames_per_step * world.step_s
        self.backend = _make_backend(
            settings.backend,
            dataclasses.replace(
                world,
                lateral_resolution_m=settings.sublane_m or world.road.lane_width_m,
                window=dataclasses.replace(
                    world.window,
                    half_length_m=settings.window_half_length_m,
                    spawn_clearance_m=min(
                        world.window.spawn_clearance_m, settings.window_half_length_m - 70.0
                    ),
                ),
            ),
            energy,
            Path(cache_dir),
        )
        self.lane_width_m = world.road.lane_width_m
        self.observation_space = spaces.Dict(
            {
                "observation": spaces.Box(-5.0, 5.0, (OBSERVATION_SIZE,), np.float32),
                "action_mask": spaces.MultiBinary(len(LANE_DECISIONS)),
            }
        )
        self.action_space = spaces.Dict(
            {
                "lane": spaces.Discrete(len(LANE_DECISIONS)),
                "params": spaces.Box(-1.0, 1.0, (len(LANE_DECISIONS), 2), np.float32),
            }
        )
        self._episode: _Episode | None = None
        self._next_route = 0
        self.last_episode: dict[str, Any] | None = None

    def _levels(self, levels, cache_dir: Path):
        """The route levels' source: an injected Levels artefact, else the level settings'
        (given, or the composed `levels` group): their file, else the packaged default
        artefact when the settings are the defaults', else the levels cut from the
        perception's scenario dataset (built or reused, cached)."""
        from enead.perception.levels import Levels, default_levels, levels_for
        from enead.world.dataset import build_dataset

        if isinstance(levels, Levels):
            return levels
        if levels is None:
            from enead.config import compose_groups

            levels = compose_groups("levels")[1]["levels"]
        packaged = default_levels(levels, self.zoo)
        if packaged is not None:
            return packaged
        records = []
        if not levels.file:
            perception = self.settings.perception
            records = list(
                build_dataset(
                    self.world, perception.dataset, perception.dataset_seed, self.energy,
                    cache_dir,
                )[0]
            )  # fmt: skip
        seed = self.settings.perception.dataset_seed
        return levels_for(records, self.zoo, levels, seed, self.world.step_s, cache_dir, "the env")

    # -- episode ----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        if "route" in options:
            index = int(options["route"])
            if not 0 <= index < len(self.routes):
                raise ValueError(
                    f"route {index}: the {self.split} split has routes 0..{len(self.routes) - 1}"
                )
        elif self.split == "test":
            index, self._next_route = self._next_route, (self._next_route + 1) % len(self.routes)
        else:
            index = int(self.np_random.integers(len(self.routes)))
        route = self.routes[index]
        configuration, level = None, self.route_level.get(route.index)
        self.backend.start(route)
        source = self.level_source
        if source is not None:  # the first prediction picks the starting configuration
            source.reset(route)
            predicted = self._classify()
            configuration = self.level_configurations[predicted - 1]
        elif self.settings.perception.assignment == "level" and level is not None:
            configuration = self.level_configurations[level - 1]
        elif self.settings.perception.mode == "emulated":
            pick = (
                index % len(self.configurations)
                if self.split == "test"
                else int(self.np_random.integers(len(self.configurations)))
            )
            configuration = self.configurations[pick]
        ego = self.backend.ego()
        self._episode = _Episode(
            route, configuration, target_lane=ego.lane, lane=ego.lane, start_speed_mps=ego.speed_mps
        )
        self._episode.accel_mps2 = ego.accel_mps2
        self._episode.lateral_m = self._lateral(ego)
        self._episode.metrics = EpisodeMetrics(route, configuration, level)
        if source is not None:
            self._episode.metrics.predicted(predicted)
            self._episode.metrics.level_switch(self.backend.time_s, predicted, configuration)
        self._stream = self._tracker = None
        self._flops_done = 0.0  # of the streams that a switch has closed
        self._switched_at_s = self.backend.time_s
        if configuration is not None:
            self._perception_seed = int(self.np_random.integers(2**31))
            self._stream = self._new_stream(configuration)
            if self.settings.perception.tracking.coast_s > 0.0:
                self._tracker = ObjectTracker(self.settings.perception.tracking)
        frame = self._frame()
        perceived = self._perceive(frame)
        observation = self._observation(ego, perceived, lateral_speed=0.0)
        info = {"route": index, "configuration": _describe(configuration), "level": level}
        return observation, info

    def _new_stream(self, configuration: Configuration):
        """The detector stream of a configuration on this route (seeded per episode and
        per switch, so reruns are identical; the first stream's seed is the one episodes had
        before switching existed)."""
        from enead.perception.stream import PerceptionStream

        if configuration.interpolation == "prediction" and configuration.skip:
            if self.predictor is None:  # loaded once, when a configuration first needs it
                from enead.perception.prediction import trained_predictor

                self.predictor = trained_predictor(self.cache_dir)
        route = self._episode.route
        switches = self._episode.metrics.switches
        rng = np.random.default_rng(
            stream_seed(
                route.seed,
                "decision",
                "perception",
                self._perception_seed,
                *([switches] if switches else []),
            )
        )
        return PerceptionStream(
            self.zoo,
            configuration,
            route.condition,
            route.severity,
            self.device,
            rng,
            self.world.step_s,
            self.predictor,
        )

    def _classify(self) -> int:
        """The level source's prediction on the current frame (the truth it renders)."""
        frame = snapshot(
            self.world.sensor,
            self.backend.time_s,
            self.backend.ego(),
            self.backend.neighbours(),
            with_occlusion=False,
        )
        level = int(self.level_source.classify(frame))
        if not 1 <= level <= len(self.level_configurations):
            raise ValueError(
                f"the level source predicted level {level}; the configuration dictionary has "
                f"levels 1..{len(self.level_configurations)}"
            )
        return level

    def _predict_level(self) -> None:
        """Assignment ``predicted``: classify when the source is due; switch configuration
        when the predicted level's differs (and the dwell time has passed)."""
        episode, now = self._episode, self.backend.time_s
        if not self.level_source.due(now):
            return
        level = self._classify()
        episode.metrics.predicted(level)
        configuration = self.level_configurations[level - 1]
        dwell = self.settings.perception.min_dwell_s
        if configuration == self._stream.configuration or now - self._switched_at_s < dwell - 1e-9:
            return
        self._flops_done += self._stream.flops
        episode.metrics.level_switch(now, level, configuration)
        self._stream = self._new_stream(configuration)
        self._switched_at_s = now

    @property
    def perception_flops(self) -> float:
        """FP32-equivalent FLOPs of this episode's perception: detectors (every stream) and
        the level source's classifications."""
        detectors = self._flops_done + (self._stream.flops if self._stream is not None else 0.0)
        return detectors + (self.level_source.flops if self.level_source is not None else 0.0)

    def _lateral(self, ego) -> float:
        """The ego's lateral position from the centre of lane 0."""
        return ego.lane * self.lane_width_m + ego.lateral_offset_m

    def _frame(self):
        """This frame's ground truth, fed to perception; occlusion only where a detector runs."""
        if self.level_source is not None and self._stream is not None:
            self._predict_level()
        frame = snapshot(
            self.world.sensor,
            self.backend.time_s,
            self.backend.ego(),
            self.backend.neighbours(),
            with_occlusion=self._stream is not None
            and (self._stream.detects_next or self.settings.perception.score_nds),
        )
        if self._stream is not None:
            self._stream.advance(frame)
            if self.settings.perception.score_nds:
                self._episode.score(ground_truth(frame), self._stream.current())
            if self._tracker is not None:  # every frame, so tracks follow at 20 Hz
                self._tracked = self._tracker.update(
                    self._detections(),
                    float(frame.time_s[0]),
                    frame.ego_xy[0],
                    float(frame.ego_heading_rad[0]),
                )
        return frame

    def _detections(self) -> Boxes:
        """The perception configuration's boxes of the last frame, above the score threshold."""
        boxes = self._stream.current()
        return boxes.select(boxes.score >= self.settings.perception.score_threshold)

    def _perceive(self, frame) -> Boxes:
        """What the policy sees of the last frame (the truth: every vehicle in range)."""
        if self._stream is None:
            return ground_truth(frame)
        return self._tracked if self._tracker is not None else self._detections()

    def action_mask(self, ego=None) -> np.ndarray:
        """Allowed lane decisions now: [left, keep, right]."""
        episode = self._episode
        ego = ego or self.backend.ego()
        settled = abs(self._lateral(ego) - episode.target_lane * self.lane_width_m) < (
            self.settings.settle_m
        )
        lanes = episode.route.lanes
        return np.array(
            [
                settled and episode.target_lane + 1 < lanes,
                True,
                settled and episode.target_lane > 0,
            ],
            dtype=np.int8,
        )

    def _observation(self, ego, perceived: Boxes, lateral_speed: float) -> dict[str, np.ndarray]:
        route = self._episode.route
        slots = surroundings(
            perceived.translation[:, :2],
            perceived.size_wlh[:, 1],
            perceived.velocity[:, 0],
            ego.speed_mps,
            self.backend.ego_size_lwh[0],
            ego.lateral_offset_m,
            self.lane_width_m,
        )
        vector = observation_vector(
            slots,
            ego.speed_mps,
            ego.accel_mps2,
            ego.lateral_offset_m,
            lateral_speed,
            route.speed_limit_mps,
            ego.lane,
            route.lanes,
            self.lane_width_m,
            self.world.sensor.range_m,
        )
        return {"observation": vector, "action_mask": self.action_mask(ego)}

    # -- step -------------------------------------------------------------------------------
    def step(self, action: dict[str, Any]):
        if self._episode is None:
            raise RuntimeError("call reset() before step()")
        episode, settings = self._episode, self.settings
        choice = int(np.asarray(action["lane"]).reshape(()))
        params = np.clip(np.asarray(action["params"], dtype=np.float32).reshape(3, 2), -1, 1)
        if not np.all(np.isfinite(params)):
            raise ValueError(f"action params are not finite: {params.tolist()}")
        if choice not in (LEFT, KEEP, RIGHT):
            raise ValueError(f"action lane = {choice}: allowed 0 (left), 1 (keep), 2 (right)")
        masked = not self.action_mask()[choice]
        if masked:
            choice = KEEP
        if choice == LEFT:
            episode.target_lane += 1
        elif choice == RIGHT:
            episode.target_lane -= 1
        steer, accel_command = (float(v) for v in params[choice])
        target_m = episode.target_lane * self.lane_width_m + steer * settings.steer_offset_m
        accel = accel_command * settings.accel_scale_mps2

        speed_before = self.backend.ego().speed_mps
        collided = False
        for _ in range(self.frames_per_step):
            self.backend.control(accel, target_m)
            self.backend.step()
            frame = self._frame()
            if not collided and self.backend.collided():
                collided = True
                # who hit whom, and whether the ego was changing lanes: the trace a
                # collision's analysis starts from
                collision = self.backend.collision() or {}
                collision["ego_changing_lane"] = episode.target_lane != episode.lane
                collision["lane_decision"] = ("left", "keep", "right")[choice]
                collision["time_s"] = round(float(self.backend.time_s), 3)
                episode.metrics.collision = collision
        perceived = self._perceive(frame)
        ego = self.backend.ego()
        lateral = self._lateral(ego)
        lateral_speed = (lateral - episode.lateral_m) / self.period_s
        accel_executed = (ego.speed_mps - speed_before) / self.period_s
        executed = params.copy()
        executed[choice] = [
            np.clip(
                (lateral - episode.target_lane * self.lane_width_m)
                / max(settings.steer_offset_m, 1e-6),
                -1,
                1,
            ),
            np.clip(accel_executed / settings.accel_scale_mps2, -1, 1),
        ]
        jerk = (accel_executed - episode.accel_mps2) / self.period_s

        # the truth: TTC, the rear vehicle and its deceleration
        truth_xy = frame.box_center[:, :2].astype(float)
        length, width = frame.box_size_wlh[:, 1], frame.box_size_wlh[:, 0]
        velocity_x = frame.box_velocity[:, 0].astype(float)
        ego_length, ego_width = self.backend.ego_size_lwh[:2]
        ttc = front_ttc_s(truth_xy, length, width, velocity_x, ego.speed_mps, ego_length, ego_width)
        if ego.lane != episode.lane or accel_executed < -settings.hard_brake_mps2:
            episode.impact_until_s = self.backend.time_s + settings.impact_window_s
        impact_window = self.backend.time_s <= episode.impact_until_s
        truth = surroundings(
            truth_xy,
            length,
            velocity_x,
            ego.speed_mps,
            ego_length,
            ego.lateral_offset_m,
            self.lane_width_m,
        )
        rear = truth.index[3]  # own_rear
        near_miss = self._near_miss(truth, frame)
        rear_decel = math.nan
        speeds = dict(zip(frame.box_track.tolist(), velocity_x.tolist(), strict=True))
        if rear >= 0:
            track = int(frame.box_track[rear])
            if track in episode.track_speed:
                rear_decel = -(velocity_x[rear] - episode.track_speed[track]) / self.period_s
        episode.track_speed = speeds
        terms = reward_terms(
            settings.reward,
            ttc_s=ttc,
            speed_mps=ego.speed_mps,
            limit_mps=episode.route.speed_limit_mps,
            jerk_mps3=jerk,
            rear_decel_mps2=0.0 if math.isnan(rear_decel) else rear_decel,
            impact_window=impact_window,
            lane_centre_offset_m=ego.lateral_offset_m,
            lane_width_m=self.lane_width_m,
            collided=collided,
            new_lane=None if choice == KEEP else new_lane_traffic(truth, choice == LEFT),
        )
        reward = total(settings.reward, terms)
        episode.steps += 1
        episode.accel_mps2, episode.lateral_m, episode.lane = accel_executed, lateral, ego.lane
        terminated = collided
        truncated = episode.steps * self.period_s >= episode.route.duration_s - 1e-9
        episode.metrics.add(
            ttc_s=ttc,
            ttc_threshold_s=settings.reward.ttc_threshold_s,
            speed_mps=ego.speed_mps,
            jerk_mps3=jerk,
            rear_decel_mps2=rear_decel if impact_window else math.nan,
            distance_m=ego.speed_mps * self.period_s,
            collided=collided,
            near_miss=near_miss,
            lane_change=ego.lane != episode.metrics.last_lane,
            lane=ego.lane,
        )
        observation = self._observation(ego, perceived, lateral_speed)
        info = {
            "rewards": terms,
            "executed_params": executed.astype(np.float32),
            "masked_action": masked,
            "ttc_s": ttc,
        }
        if terminated or truncated:
            # on a 40-s route the kinetic energy the ego starts with is a large share of its
            # net energy: a drive that slows down gets it back through recuperation
            moving_mass_kg = self.energy.mass_kg + self.energy.rotating_mass_kg
            kinetic_j = 0.5 * moving_mass_kg * (ego.speed_mps**2 - episode.start_speed_mps**2)
            self.last_episode = episode.metrics.finish(
                self.backend.energy_wh(),
                self.perception_flops,
                self.device,
                classifier_flops=self.level_source.flops if self.level_source else 0.0,
                scored=episode.scored() if settings.perception.score_nds else None,
                kinetic_wh=kinetic_j / 3600.0,
                step_s=self.period_s,
                frames_per_step=self.frames_per_step,
            )
            info["episode"] = self.last_episode
        return observation, reward, terminated, truncated, info

    def _near_miss(self, truth, frame) -> bool:
        """Whether a bumper gap in the ego's lane is below the follower's minGap: what SUMO's
        default rule registers as a collision without contact (reported beside the contact
        collisions, which are the count; docs/world.md)."""
        front, rear = truth.index[2], truth.index[3]  # own_front, own_rear
        if front >= 0 and 0.0 <= truth.gap_m[2] < EGO_MIN_GAP_M:
            return True
        if rear >= 0:
            follower_gap = -truth.gap_m[3]
            return 0.0 <= follower_gap < self.backend.min_gap_m(int(frame.box_track[rear]))
        return False

    def close(self) -> None:
        self.backend.close()


def _describe(configuration: Configuration | None) -> dict[str, Any] | None:
    return asdict(configuration) if configuration is not None else None


def _make_backend(name: str, world, energy, cache_dir: Path):
    if name == "sumo":
        from enead.decision.backends.sumo import SumoBackend

        return SumoBackend(world, energy, cache_dir)
    if name == "highway":
        from enead.decision.backends.highway import HighwayBackend

        return HighwayBackend(world, energy, cache_dir)
    raise ValueError(f"unknown backend {name!r}; choose one of {list(BACKENDS)}")
