"""A perception configuration run online, frame by frame, for closed-loop driving.

The configuration evaluator (enead.perception.configuration) scores a configuration on
recorded clips; a driving policy needs the same perception while it changes the ego's path.
:class:`PerceptionStream` runs the configuration's detector emulator on key frames (every
``skip + 1``-th frame, :class:`~enead.perception.streaming.StreamingEmulator`) and fills the
frames between with the configured interpolation, using the evaluator's own filling
functions (``fill_linear``, ``Predictor.fill``) on a window of the frames seen so far. Only
the past is used: a skipped frame takes the last key frame's detections forward. Every
number it produces is emulated.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from enead.config.schemas import DeviceProfile
from enead.energy.perception import fp32_equivalent_flops
from enead.perception.configuration import Configuration, fill_linear
from enead.perception.nds import Boxes
from enead.perception.streaming import StreamingEmulator
from enead.perception.zoo import PerceptionConfig
from enead.world.clip import Clip


@dataclass
class _Window:
    """Ego poses of recent frames: what the filling functions read from a clip."""

    time_s: np.ndarray
    ego_xy: np.ndarray
    ego_heading_rad: np.ndarray


class PerceptionStream:
    """One configuration, one scenario's condition: ``step(frame) -> detections``."""

    def __init__(
        self,
        zoo: PerceptionConfig,
        configuration: Configuration,
        condition: str,
        severity: int,
        device: DeviceProfile,
        rng: np.random.Generator,
        step_s: float = 0.05,
        predictor=None,
    ) -> None:
        model = zoo.model(configuration.model)
        # a gated model (EcoFusion) runs the branch of the scene's condition
        branch = zoo.model(model.branches[condition]) if model.branches else model
        if configuration.interpolation == "prediction" and configuration.skip and not predictor:
            raise RuntimeError(
                "interpolation 'prediction' needs the trajectory predictor: train it with "
                "`python -m enead.train +experiment=predictor`"
            )
        self.configuration, self.step_s, self.predictor = configuration, step_s, predictor
        self.emulator = StreamingEmulator(branch.emulator, condition, severity, rng, step_s)
        self.flops_per_run = fp32_equivalent_flops(
            branch.cost.gflops_per_run * 1e9, branch.cost.precision, device
        )
        self.flops = 0.0  # FP32-equivalent, detector runs and predictor together
        self.runs = 0
        self.frame = 0  # frames seen
        history = 1 if configuration.interpolation == "linear" else _prediction_history()
        period = configuration.skip + 1
        self._poses: deque[tuple[float, float, float, float]] = deque(maxlen=history * period)
        self._keys: deque[tuple[int, Boxes]] = deque(maxlen=history)
        self._predicted = None  # (key frame, Predictor.predict_keys of the kept keys, offset)

    @property
    def detects_next(self) -> bool:
        """Whether the next frame is a key frame (the detector runs, and needs occlusion)."""
        return self.frame % (self.configuration.skip + 1) == 0

    def step(self, frame: Clip) -> Boxes:
        """The perceived boxes (frame index 0, ego frame) of a one-frame ground-truth clip."""
        self.advance(frame)
        return self.current()

    def advance(self, frame: Clip) -> None:
        """Take the next frame: its ego pose, and on a key frame the detector's output."""
        period = self.configuration.skip + 1
        self._poses.append(
            (
                float(frame.time_s[0]),
                float(frame.ego_xy[0, 0]),
                float(frame.ego_xy[0, 1]),
                float(frame.ego_heading_rad[0]),
            )
        )
        index = self.frame
        self.frame += 1
        if index % period == 0:
            detections = self.emulator.step(frame, elapsed=period if index else 1)
            self._keys.append((index, detections))
            self.runs += 1
            self.flops += self.flops_per_run

    def current(self) -> Boxes:
        """The perceived boxes of the last frame taken (filled when it was skipped)."""
        index = self.frame - 1
        if index < 0:
            raise RuntimeError("PerceptionStream.current() before any frame")
        key_index, detections = self._keys[-1]
        if key_index == index:
            return detections
        return self._fill(index)

    def _fill(self, index: int) -> Boxes:
        """Skipped frame ``index`` from the key frames kept, by the configured interpolation:
        the last key frame's detections moved at their velocity (what the linear filling
        reads of a clip: that key frame's pose and this frame's), and with ``prediction``
        the network's positions for the tracks it predicts (the window's key frames and
        their poses; computed once per key frame, as they are the same until the next)."""
        key_index, key = self._keys[-1]
        poses = np.asarray([self._poses[key_index - index - 1], self._poses[-1]])
        filled = fill_linear(
            _Window(poses[:, 0], poses[:, 1:3], poses[:, 3]), key, np.zeros(2, int)
        )
        out = filled.select(filled.frame == 1)
        if self.configuration.interpolation == "prediction":
            predicted, offset = self._predicted_keys(index)
            if predicted is not None:
                if index == key_index + 1:
                    # the network predicts every horizon of an object at once, so its FLOPs
                    # count once per key frame: the latest key frame's share of the window's
                    self.flops += predicted.flops * len(key) / (offset + len(key))
                n = len(out)
                predicted.place(
                    out,
                    offset + np.arange(n),  # the key frame's rows among the kept key frames'
                    np.full(n, index - key_index),
                    np.full(n, poses[1, 3]),
                    np.tile(poses[1, 1:3], (n, 1)),
                )
        out.frame = np.zeros(len(out), dtype=int)
        return out

    def _predicted_keys(self, index: int):
        """(the predictor's PredictedKeys of the kept key frames or None, the latest key
        frame's first row among them), for the key frames kept at frame ``index``."""
        key_index = self._keys[-1][0]
        if self._predicted is None or self._predicted[0] != key_index:
            first = self._keys[0][0]
            poses = np.asarray(self._poses)[-(index - first + 1) :]  # frames first..index
            window = _Window(poses[:, 0], poses[:, 1:3], poses[:, 3])
            keys = Boxes.concat(
                [boxes for _, boxes in self._keys], [k - first for k, _ in self._keys]
            )
            period = self.configuration.skip + 1
            key_of_frame = (np.arange(index - first + 1) // period) * period
            predicted = self.predictor.predict_keys(window, keys, key_of_frame, self.step_s)
            self._predicted = (key_index, predicted, len(keys) - len(self._keys[-1][1]))
        return self._predicted[1], self._predicted[2]


def _prediction_history() -> int:
    from enead.perception.prediction import HISTORY

    return HISTORY
