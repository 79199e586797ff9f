"""The scenario-difficulty classifier in the closed loop: EneAD's level source.

Every ``1 / rate_hz`` seconds of driving the source renders the ego's six cameras from the
simulator's current frame (enead.classifier.render, the renderer the classifier was trained
on), degrades the image by the route's weather and light (enead.classifier.corruption) and
runs the classifier with MC dropout (encode once, T head passes; an uncertain result means
the hardest level). The level it returns picks the perception configuration from the
dictionary (enead.decision.env, ``perception.assignment: predicted``). Its FLOPs per
classification, from torch's flop counter on the loaded network, count into Ene-P (their
share is Ene-Q).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from enead.config.schemas import spec
from enead.utils.run import stream_seed


@dataclass
class ClassifierLoopSettings:
    checkpoint: str | None = spec(
        None,
        help="the classifier's Lightning checkpoint (<classifier run>/checkpoints/last.ckpt; "
        "make reproduce passes the classifier stage's)",
    )
    rate_hz: float = spec(
        1.0,
        help="classifications per second of driving (the perception runs at 20 Hz)",
        unit="Hz",
        exclusive_min=0.0,
        max=20.0,
    )
    threshold: float | None = spec(
        None,
        help="the MC-dropout rule's G in the loop (u > G -> the hardest level); null = the "
        "checkpoint's `classifier.mc.threshold` (the paper's 0.02 by default)",
        min=0.0,
    )
    vote_window: int = spec(
        5,
        help="the level returned is the most frequent of the last this many MC-dropout "
        "decisions of the route (ties: the harder level); 1 = each decision as it is",
        min=1,
        max=100,
    )


def load_classifier(path: str | Path):
    """The classifier of a checkpoint, in eval mode and float32; a missing, truncated or
    foreign file is refused naming it (checked at a run's start, before any driving)."""
    from enead.classifier.model import DifficultyClassifier

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"no classifier checkpoint at {path}: train one with "
            "`python -m enead.train +experiment=classifier` (<run dir>/checkpoints/last.ckpt)"
        )
    try:
        model = DifficultyClassifier.load_from_checkpoint(path, map_location="cpu")
    except Exception as error:  # torch's unpickling errors name neither file nor remedy
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error)
        raise ValueError(
            f"{path} is not a classifier checkpoint of `+experiment=classifier` ({first})"
        ) from None
    return model.float().eval()


class ClassifierLevelSource:
    """``reset(route)``, ``due(time_s)``, ``classify(frame) -> level`` (1 = easiest), ``flops``."""

    def __init__(
        self,
        checkpoint: str | Path,
        rate_hz: float,
        lane_width_m: float,
        seed: int,
        vote_window: int = 1,
        threshold: float | None = None,
    ):
        from enead.classifier.experiment import flops_per_image

        self.model = load_classifier(checkpoint)
        height, width = self.model.hparams.image_hw
        self.tile_hw = (height // 2, width // 3)  # the 2 x 3 camera mosaic
        self.levels = int(self.model.hparams.levels)
        self.flops_per_classification = flops_per_image(self.model, (height, width))["total"]
        self.period_s = 1.0 / rate_hz
        self.lane_width_m, self.seed = lane_width_m, seed
        self.vote_window = vote_window
        self.threshold = threshold  # None: the checkpoint's G
        self.decisions: list[int] = []  # this route's MC-dropout decisions, 1..k
        # this route's classifications before the rule: [argmax level 1..k, uncertainty u],
        # so that any other G's decisions follow from the same drive
        self.classifications: list[list[float]] = []
        self.route = self.renderer = None
        self.flops, self.count, self._next_s = 0.0, 0, -math.inf

    def reset(self, route) -> None:
        from enead.classifier.render import RoadGeometry, SurroundRenderer

        self.route = route
        self.renderer = SurroundRenderer(RoadGeometry(route.lanes, self.lane_width_m), self.tile_hw)
        self.flops, self.count, self._next_s = 0.0, 0, -math.inf
        self.decisions, self.classifications = [], []

    def due(self, time_s: float) -> bool:
        return time_s >= self._next_s - 1e-9

    @torch.no_grad()
    def classify(self, frame) -> int:
        """The MC-dropout level (1..k) of a one-frame clip of the simulator's truth."""
        from enead.classifier.corruption import corrupt

        route = self.route
        clean = self.renderer.render(frame, 0)
        image_seed = int(
            stream_seed(self.seed, "loop-image", route.seed, self.count).generate_state(1)[0]
        )
        image = corrupt(clean, route.condition, route.severity, image_seed)
        batch = torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1)))[None]
        # the dropout masks too are seeded per classification, so a drive predicts the same
        # levels whichever process runs it and whatever ran before (torch's RNG is global)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(image_seed)
            decision = self.model.mc_predict(batch, self.threshold)
        self.flops += self.flops_per_classification
        self.count += 1
        self._next_s = float(frame.time_s[0]) + self.period_s
        self.decisions.append(int(decision.level[0]) + 1)
        self.classifications.append(
            [int(decision.raw_level[0]) + 1, float(decision.uncertainty[0])]
        )
        return vote(self.decisions[-self.vote_window :])


def vote(decisions: list[int]) -> int:
    """The most frequent level of ``decisions``; ties go to the harder (higher) level, as an
    uncertain classification does."""
    counts = np.bincount(decisions)
    return int(np.flatnonzero(counts == counts.max())[-1])


@dataclass
class ClassifierSourceFactory:
    """A picklable maker of the source, for evaluation worker processes."""

    checkpoint: str
    rate_hz: float
    lane_width_m: float
    seed: int
    vote_window: int = 1
    threshold: float | None = None

    def __call__(self) -> ClassifierLevelSource:
        return ClassifierLevelSource(
            self.checkpoint,
            self.rate_hz,
            self.lane_width_m,
            self.seed,
            self.vote_window,
            self.threshold,
        )
