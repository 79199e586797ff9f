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

Parts: the routes, their levels and configurations are a ``RoutePlan``
(enead.decision.route_plan, built by the experiment and injected); the ego's perception is
``OnboardPerception`` (enead.decision.onboard); the simulator is a backend
(enead.decision.backends); ``step`` reads as its named parts: the decision, the drive through
the period's frames, the executed parameters, the truth, the reward, the record.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from enead.decision.env_settings import (  # noqa: F401  (re-exported: the env's vocabulary)
    ASSIGNMENTS,
    BACKENDS,
    KEEP,
    LANE_DECISIONS,
    LEFT,
    PERCEPTION_MODES,
    RIGHT,
    EnvSettings,
    PerceptionSettings,
)
from enead.decision.episode import Episode, StepTruth
from enead.decision.metrics import EpisodeMetrics
from enead.decision.observation import (
    OBSERVATION_SIZE,
    front_ttc_s,
    observation_vector,
    surroundings,
)
from enead.decision.onboard import OnboardPerception
from enead.decision.reward import new_lane_traffic, reward_terms, total
from enead.decision.route_plan import RoutePlan
from enead.perception.configuration import Configuration
from enead.perception.nds import Boxes
from enead.utils.scalar import clamp
from enead.world.scenario import ScenarioSpec
from enead.world.sim import EGO_MIN_GAP_M

log = logging.getLogger(__name__)


def _spaces() -> tuple[spaces.Dict, spaces.Dict]:
    """(observation space, action space), new objects per env (a space holds its own RNG)."""
    observation = spaces.Dict(
        {
            "observation": spaces.Box(-5.0, 5.0, (OBSERVATION_SIZE,), np.float32),
            "action_mask": spaces.MultiBinary(len(LANE_DECISIONS)),
        }
    )
    action = spaces.Dict(
        {
            "lane": spaces.Discrete(len(LANE_DECISIONS)),
            "params": spaces.Box(-1.0, 1.0, (len(LANE_DECISIONS), 2), np.float32),
        }
    )
    return observation, action


class DrivingEnv(gym.Env):
    """Highway driving with parameterized actions; see the module docstring.

    ``plan``: the routes, their levels and configurations (enead.decision.route_plan), built
    by the experiment; without one the env builds it from its settings (``gym.make``)."""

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
        plan: RoutePlan | None = None,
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
        self.cache_dir = Path(cache_dir)
        self.level_source = _checked_level_source(settings, level_source)
        self.plan = plan or RoutePlan.build(
            settings,
            split,
            world=world,
            energy=energy,
            zoo=zoo,
            cache_dir=cache_dir,
            levels=levels,
            source_levels=getattr(self.level_source, "levels", None),
        )
        self.frames_per_step = max(1, round(settings.decision_period_s / world.step_s))
        self.period_s = self.frames_per_step * world.step_s
        self.backend = _backend_for(settings, world, energy, self.cache_dir)
        self.lane_width_m = world.road.lane_width_m
        self.perception = OnboardPerception(
            settings.perception,
            self.backend,
            zoo=zoo,
            device=device,
            sensor=world.sensor,
            step_s=world.step_s,
            level_configurations=self.plan.level_configurations,
            cache_dir=self.cache_dir,
            predictor=predictor,
            level_source=self.level_source,
        )
        self.observation_space, self.action_space = _spaces()
        self._episode: Episode | None = None
        self._next_route = 0
        self.last_episode: dict[str, Any] | None = None

    @property
    def routes(self) -> list[ScenarioSpec]:
        return self.plan.routes

    @property
    def route_level(self) -> dict[int, int]:
        return self.plan.route_level

    @property
    def perception_flops(self) -> float:
        return self.perception.flops

    # -- episode ----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        index = self._route_index(options or {})
        route = self.routes[index]
        level = self.route_level.get(route.index)
        self.backend.start(route)
        source = self.level_source
        if source is not None:  # the first prediction picks the starting configuration
            source.reset(route)
            predicted = self.perception.classify()
            configuration = self.plan.level_configurations[predicted - 1]
        else:
            configuration = self._assigned_configuration(index, level)
        ego = self.backend.ego()
        episode = self._episode = Episode(
            route, configuration, target_lane=ego.lane, lane=ego.lane, start_speed_mps=ego.speed_mps
        )
        episode.accel_mps2, episode.lateral_m = ego.accel_mps2, self._lateral(ego)
        episode.metrics = EpisodeMetrics(route, configuration, level)
        if source is not None:
            episode.metrics.predicted(predicted)
            episode.metrics.level_switch(self.backend.time_s, predicted, configuration)
        seed = int(self.np_random.integers(2**31)) if configuration is not None else 0
        self.perception.begin(episode, configuration, seed)
        frame = self.perception.frame()
        observation = self._observation(ego, self.perception.perceived(frame), lateral_speed=0.0)
        info = {"route": index, "configuration": _describe(configuration), "level": level}
        return observation, info

    def _route_index(self, options: dict) -> int:
        """The route asked for, else the next test route in turn, else a random training one."""
        if "route" in options:
            index = int(options["route"])
            if not 0 <= index < len(self.routes):
                raise ValueError(
                    f"route {index}: the {self.split} split has routes 0..{len(self.routes) - 1}"
                )
            return index
        if self.split == "test":
            index, self._next_route = self._next_route, (self._next_route + 1) % len(self.routes)
            return index
        return int(self.np_random.integers(len(self.routes)))

    def _assigned_configuration(self, index: int, level: int | None) -> Configuration | None:
        """The route's configuration without a level source: its level's, or a drawn one."""
        perception = self.settings.perception
        if perception.assignment == "level" and level is not None:
            return self.plan.level_configurations[level - 1]
        if perception.mode != "emulated":
            return None
        configurations = self.plan.configurations
        if self.split == "test":
            return configurations[index % len(configurations)]
        return configurations[int(self.np_random.integers(len(configurations)))]

    def _lateral(self, ego) -> float:
        """The ego's lateral position from the centre of lane 0."""
        return ego.lane * self.lane_width_m + ego.lateral_offset_m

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
        episode = self._episode
        choice, params, masked = self._decision(action)
        speed_before = self.backend.ego().speed_mps
        frame, collided = self._drive(choice, params)
        perceived = self.perception.perceived(frame)
        ego = self.backend.ego()
        executed, lateral, accel_executed = self._executed(choice, params, ego, speed_before)
        lateral_speed = (lateral - episode.lateral_m) / self.period_s
        jerk = (accel_executed - episode.accel_mps2) / self.period_s
        truth = self._truth(frame, ego, accel_executed)
        terms = reward_terms(
            self.settings.reward,
            ttc_s=truth.ttc_s,
            speed_mps=ego.speed_mps,
            limit_mps=episode.route.speed_limit_mps,
            jerk_mps3=jerk,
            rear_decel_mps2=0.0 if math.isnan(truth.rear_decel_mps2) else truth.rear_decel_mps2,
            impact_window=truth.impact_window,
            lane_centre_offset_m=ego.lateral_offset_m,
            lane_width_m=self.lane_width_m,
            collided=collided,
            new_lane=None if choice == KEEP else new_lane_traffic(truth.slots, choice == LEFT),
        )
        self._record(ego, truth, jerk, collided)
        episode.accel_mps2, episode.lateral_m, episode.lane = accel_executed, lateral, ego.lane
        terminated = collided
        truncated = episode.steps * self.period_s >= episode.route.duration_s - 1e-9
        info = {
            "rewards": terms,
            "executed_params": executed.astype(np.float32),
            "masked_action": masked,
            "ttc_s": truth.ttc_s,
        }
        if terminated or truncated:
            info["episode"] = self.last_episode = self._finish(ego)
        observation = self._observation(ego, perceived, lateral_speed)
        return observation, total(self.settings.reward, terms), terminated, truncated, info

    def _decision(self, action: dict[str, Any]) -> tuple[int, np.ndarray, bool]:
        """The lane decision (a masked one executed as keep), its parameters and whether it
        was masked; the target lane moves with a change."""
        choice = int(np.asarray(action["lane"]).reshape(()))
        params = np.clip(np.asarray(action["params"], dtype=np.float32).reshape(3, 2), -1, 1)
        if not np.all(np.isfinite(params)):
            raise ValueError(f"action params are not finite: {params.tolist()}")
        if choice not in (LEFT, KEEP, RIGHT):
            raise ValueError(f"action lane = {choice}: allowed 0 (left), 1 (keep), 2 (right)")
        masked = not self.action_mask()[choice]
        if masked:
            choice = KEEP
        self._episode.target_lane += {LEFT: 1, KEEP: 0, RIGHT: -1}[choice]
        return choice, params, masked

    def _drive(self, choice: int, params: np.ndarray):
        """The decision period's frames: control, simulate, perceive; (last frame, collided).
        The first collision is recorded with who hit whom and whether the ego was changing
        lanes: the trace a collision's analysis starts from."""
        episode, settings = self._episode, self.settings
        steer, accel_command = (float(v) for v in params[choice])
        target_m = episode.target_lane * self.lane_width_m + steer * settings.steer_offset_m
        accel = accel_command * settings.accel_scale_mps2
        collided = False
        for _ in range(self.frames_per_step):
            self.backend.control(accel, target_m)
            self.backend.step()
            frame = self.perception.frame()
            if not collided and self.backend.collided():
                collided = True
                collision = self.backend.collision() or {}
                collision["ego_changing_lane"] = episode.target_lane != episode.lane
                collision["lane_decision"] = LANE_DECISIONS[choice]
                collision["time_s"] = round(float(self.backend.time_s), 3)
                episode.metrics.collision = collision
        return frame, collided

    def _executed(self, choice: int, params: np.ndarray, ego, speed_before: float):
        """(the parameters as executed, the ego's lateral position, its mean acceleration):
        the chosen slot holds the measured steering and acceleration, the others the policy's."""
        settings, target_lane = self.settings, self._episode.target_lane
        lateral = self._lateral(ego)
        accel_executed = (ego.speed_mps - speed_before) / self.period_s
        executed = params.copy()
        steering = (lateral - target_lane * self.lane_width_m) / max(settings.steer_offset_m, 1e-6)
        executed[choice] = [
            clamp(steering, -1, 1),
            clamp(accel_executed / settings.accel_scale_mps2, -1, 1),
        ]
        return executed, lateral, accel_executed

    def _truth(self, frame, ego, accel_executed: float) -> StepTruth:
        """The truth of the last frame: TTC, the surrounding slots, the rear vehicle's
        deceleration and whether an impact window (a lane change or hard braking) is open."""
        episode, settings = self._episode, self.settings
        truth_xy = frame.box_center[:, :2].astype(float)
        length, width = frame.box_size_wlh[:, 1], frame.box_size_wlh[:, 0]
        velocity_x = frame.box_velocity[:, 0].astype(float)
        ego_length, ego_width = self.backend.ego_size_lwh[:2]
        ttc = front_ttc_s(truth_xy, length, width, velocity_x, ego.speed_mps, ego_length, ego_width)
        if ego.lane != episode.lane or accel_executed < -settings.hard_brake_mps2:
            episode.impact_until_s = self.backend.time_s + settings.impact_window_s
        slots = surroundings(
            truth_xy,
            length,
            velocity_x,
            ego.speed_mps,
            ego_length,
            ego.lateral_offset_m,
            self.lane_width_m,
        )
        rear, rear_decel = slots.index[3], math.nan  # own_rear
        if rear >= 0:
            track = int(frame.box_track[rear])
            if track in episode.track_speed:
                rear_decel = -(velocity_x[rear] - episode.track_speed[track]) / self.period_s
        episode.track_speed = dict(zip(frame.box_track.tolist(), velocity_x.tolist(), strict=True))
        impact_window = self.backend.time_s <= episode.impact_until_s
        near_miss = self._near_miss(slots, frame)
        return StepTruth(ttc, slots, rear_decel, impact_window, near_miss)

    def _record(self, ego, truth: StepTruth, jerk: float, collided: bool) -> None:
        """The step into the episode's metrics."""
        episode = self._episode
        episode.steps += 1
        episode.metrics.add(
            ttc_s=truth.ttc_s,
            ttc_threshold_s=self.settings.reward.ttc_threshold_s,
            speed_mps=ego.speed_mps,
            jerk_mps3=jerk,
            rear_decel_mps2=truth.rear_decel_mps2 if truth.impact_window else math.nan,
            distance_m=ego.speed_mps * self.period_s,
            collided=collided,
            near_miss=truth.near_miss,
            lane_change=ego.lane != episode.metrics.last_lane,
            lane=ego.lane,
        )

    def _finish(self, ego) -> dict[str, Any]:
        """The episode's record. On a 40-s route the kinetic energy the ego starts with is a
        large share of its net energy: a drive that slows down gets it back through
        recuperation, so the record carries the change (Ene-D's steady form)."""
        episode = self._episode
        moving_mass_kg = self.energy.mass_kg + self.energy.rotating_mass_kg
        kinetic_j = 0.5 * moving_mass_kg * (ego.speed_mps**2 - episode.start_speed_mps**2)
        return episode.metrics.finish(
            self.backend.energy_wh(),
            self.perception.flops,
            self.device,
            classifier_flops=self.level_source.flops if self.level_source else 0.0,
            classifications=getattr(self.level_source, "classifications", None),
            scored=episode.scored() if self.settings.perception.score_nds else None,
            kinetic_wh=kinetic_j / 3600.0,
            step_s=self.period_s,
            frames_per_step=self.frames_per_step,
        )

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


def _checked_level_source(settings: EnvSettings, level_source):
    """The level source when assignment `predicted` uses one (it needs one), else None."""
    perception = settings.perception
    predicted = perception.mode == "emulated" and perception.assignment == "predicted"
    if predicted and level_source is None:
        raise ValueError(
            "perception.assignment = predicted needs a level source (level_source=, "
            "for example enead.pipeline.ClassifierLevelSource); `level` uses the "
            "true route levels"
        )
    return level_source if predicted else None


def _backend_for(settings: EnvSettings, world, energy, cache_dir: Path):
    """The simulator, its traffic window and sublane resolution the env's."""
    world = dataclasses.replace(
        world,
        lateral_resolution_m=settings.sublane_m or world.road.lane_width_m,
        window=dataclasses.replace(
            world.window,
            half_length_m=settings.window_half_length_m,
            spawn_clearance_m=min(
                world.window.spawn_clearance_m, settings.window_half_length_m - 70.0
            ),
        ),
    )
    if settings.backend == "sumo":
        from enead.decision.backends.sumo import SumoBackend

        return SumoBackend(world, energy, cache_dir, settings.lateral_model)
    if settings.backend == "highway":
        from enead.decision.backends.highway import HighwayBackend

        return HighwayBackend(world, energy, cache_dir)
    raise ValueError(f"unknown backend {settings.backend!r}; choose one of {list(BACKENDS)}")
