"""One episode's running state in the driving env, and what a step reads of the truth."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from enead.decision.metrics import EpisodeMetrics
from enead.perception.configuration import Configuration
from enead.perception.nds import BOX_FIELDS, Boxes
from enead.world.scenario import ScenarioSpec


@dataclass
class Episode:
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


@dataclass
class StepTruth:
    """What the reward and the metrics read of the last frame: the simulator's truth."""

    ttc_s: float
    slots: Any  # enead.decision.observation.Surroundings of the true boxes
    rear_decel_mps2: float  # nan without a rear vehicle seen on the previous step too
    impact_window: bool
    near_miss: bool
