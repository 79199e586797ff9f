"""The ego's perception on one route: the detector stream, the tracker, level switching, FLOPs.

Every frame (20 Hz) ``frame()`` renders the simulator's truth (occlusion only where a
detector runs), advances the configuration's detector stream on it (key frames, interpolated
skipped frames, detector errors, misses, ghosts: every number emulated) and links the
detections into tracks that coast through short runs of misses (enead.perception.tracking).
Under assignment ``predicted`` a *level source* classifies the scene when it is due; a new
level switches the configuration (a new stream whose first frame is a key frame; the tracker
carries on), at most once per ``min_dwell_s``. ``perceived(frame)`` is what the policy sees:
the tracks, the detections, or the truth (``mode=ground_truth``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from enead.decision.env_settings import PerceptionSettings
from enead.perception.configuration import Configuration
from enead.perception.emulator import ground_truth
from enead.perception.nds import Boxes
from enead.perception.tracking import ObjectTracker
from enead.utils.run import stream_seed
from enead.world.clip import snapshot


class OnboardPerception:
    def __init__(
        self,
        settings: PerceptionSettings,
        backend,
        *,
        zoo,
        device,
        sensor,
        step_s: float,
        level_configurations: list[Configuration],
        cache_dir: Path,
        predictor=None,
        level_source=None,
    ) -> None:
        self.settings, self.backend = settings, backend
        self.zoo, self.device, self.sensor, self.step_s = zoo, device, sensor, step_s
        self.level_configurations = level_configurations
        self.cache_dir, self.predictor, self.level_source = cache_dir, predictor, level_source
        self.stream = self.tracker = None
        self._episode = None

    def begin(self, episode, configuration: Configuration | None, seed: int) -> None:
        """A new route: ``configuration``'s stream (None: ground truth), seeded by ``seed``."""
        self._episode = episode
        self.stream = self.tracker = None
        self._flops_done = 0.0  # of the streams that a switch has closed
        self._switched_at_s = self.backend.time_s
        self._seed = seed
        if configuration is not None:
            self.stream = self._new_stream(configuration)
            if self.settings.tracking.coast_s > 0.0:
                self.tracker = ObjectTracker(self.settings.tracking)

    @property
    def flops(self) -> float:
        """FP32-equivalent FLOPs of this episode's perception: detectors (every stream) and
        the level source's classifications."""
        detectors = self._flops_done + (self.stream.flops if self.stream is not None else 0.0)
        return detectors + (self.level_source.flops if self.level_source is not None else 0.0)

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
                route.seed, "decision", "perception", self._seed, *([switches] if switches else [])
            )
        )
        return PerceptionStream(
            self.zoo,
            configuration,
            route.condition,
            route.severity,
            self.device,
            rng,
            self.step_s,
            self.predictor,
        )

    def classify(self) -> int:
        """The level source's prediction on the current frame (the truth it renders)."""
        frame = snapshot(
            self.sensor,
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
        level = self.classify()
        episode.metrics.predicted(level)
        configuration = self.level_configurations[level - 1]
        dwell = self.settings.min_dwell_s
        if configuration == self.stream.configuration or now - self._switched_at_s < dwell - 1e-9:
            return
        self._flops_done += self.stream.flops
        episode.metrics.level_switch(now, level, configuration)
        self.stream = self._new_stream(configuration)
        self._switched_at_s = now

    def frame(self):
        """This frame's ground truth, fed to perception; occlusion only where a detector runs."""
        if self.level_source is not None and self.stream is not None:
            self._predict_level()
        stream = self.stream
        frame = snapshot(
            self.sensor,
            self.backend.time_s,
            self.backend.ego(),
            self.backend.neighbours(),
            with_occlusion=stream is not None and (stream.detects_next or self.settings.score_nds),
        )
        if stream is not None:
            stream.advance(frame)
            if self.settings.score_nds:
                self._episode.score(ground_truth(frame), stream.current())
            if self.tracker is not None:  # every frame, so tracks follow at 20 Hz
                self._tracked = self.tracker.update(
                    self._detections(),
                    float(frame.time_s[0]),
                    frame.ego_xy[0],
                    float(frame.ego_heading_rad[0]),
                )
        return frame

    def _detections(self) -> Boxes:
        """The perception configuration's boxes of the last frame, above the score threshold."""
        boxes = self.stream.current()
        return boxes.select(boxes.score >= self.settings.score_threshold)

    def perceived(self, frame) -> Boxes:
        """What the policy sees of the last frame (the truth: every vehicle in range)."""
        if self.stream is None:
            return ground_truth(frame)
        return self._tracked if self.tracker is not None else self._detections()
