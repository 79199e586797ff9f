"""The detector emulator one frame at a time, for closed-loop driving, as one compiled step.

A policy changes the ego's path, so the future ground truth is unknown and the whole-clip
:func:`enead.perception.emulator.emulate` cannot be used. :class:`StreamingEmulator` keeps
each track's AR(1) state (one latent for misses, nine for the errors) from frame to frame,
and the live ghost tracks, and emits the detections of each new frame: the recurrence of the
whole-clip emulator's AR(1) processes, step by step, with the same error model
(enead.perception.error_model). A track that leaves the sensor's range and returns starts a
fresh state. The random stream differs from :func:`emulate`'s, the statistics do not
(tested).

The whole frame (the tracks' states, their draws, the error model, the ghosts' births,
deaths and boxes) is one numba function that draws from the emulator's numpy ``Generator``
itself, in the order the numpy formulation drew (numba's Generator methods give numpy's
streams bit for bit): per frame the closed loop paid for about forty small numpy calls,
more than for their arithmetic. The numpy formulation it replaced is the tests' reference
(tests/reference_numpy.py). Every number it produces is emulated.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from enead.perception.emulator import (
    CLASS_MEAN_WLH,
    GHOST_CLASS_CDF,
    MOVING,
    MOVING_SPEED_MPS,
    NO_POINTS_OCCLUSION,
    STOPPED,
    EmulatorParams,
    ar1_coefficients,
    model_constants,
)
from enead.perception.error_model import continue_states, observe_rows
from enead.perception.nds import VEHICLE_CLASSES, Boxes
from enead.world.clip import Clip

MEAN_WLH = np.array([CLASS_MEAN_WLH[name] for name in VEHICLE_CLASSES])
# a ghost's values: centre x, y, size w, l, h, yaw, velocity x, y, score logit (floats) and
# class, attribute, age in frames, lifetime in frames (integers)
GHOST_FLOATS, GHOST_INTS = 9, 4


class StreamingEmulator:
    """The whole-clip emulator's error model, one frame at a time: ``step(frame)``."""

    def __init__(
        self,
        params: EmulatorParams,
        condition: str,
        severity: int,
        rng: np.random.Generator,
        step_s: float = 0.05,
    ) -> None:
        self.params, self.rng, self.step_s = params, rng, step_s
        self.effect = params.effect(condition, severity)
        self._class_logit, self._constants = model_constants(params, self.effect)
        rho_detect, rho_error = ar1_coefficients(params, step_s)
        self._rho = np.array([rho_detect] + [rho_error] * 9)
        fp, scores = params.false_positives, params.scores
        self._ghost_constants = np.array(
            [
                fp.rate_per_frame * self.effect[2],  # births per frame (Poisson mean)
                fp.lifetime_s / step_s,  # mean lifetime in frames (exponential)
                scores.fp_offset,
                scores.noise_std,
                step_s,
            ]
        )
        self._tracks = np.zeros(0, dtype=np.int64)  # sorted ids of the last frame's tracks
        self._state = np.zeros((0, 10))
        self._ghost_floats = np.zeros((0, GHOST_FLOATS))
        self._ghost_ints = np.zeros((0, GHOST_INTS), dtype=np.int64)

    def step(self, frame: Clip, elapsed: int = 1) -> Boxes:
        """Detections (frame index 0) of a one-frame clip of ground truth.

        ``elapsed``: frames since the previous call. A configuration that skips frames runs
        the detector on key frames only; its errors then decorrelate over the whole gap, as
        they do when key frames are picked from a whole-clip emulation.
        """
        if frame.frames != 1:
            raise ValueError(f"StreamingEmulator.step takes one frame, got {frame.frames}")
        if elapsed < 1:
            raise ValueError(f"elapsed = {elapsed}: at least one frame passes between calls")
        # the attribute as ground_truth() derives it (numpy's float32 hypot, every row)
        speed = np.hypot(frame.box_velocity[:, 0], frame.box_velocity[:, 1])
        (
            self._tracks,
            self._state,
            self._ghost_floats,
            self._ghost_ints,
            translation,
            size_wlh,
            yaw,
            velocity,
            class_id,
            attribute,
            score,
        ) = emulate_frame(
            self.rng,
            int(elapsed),
            self._rho,
            frame.box_track,
            frame.box_center,
            frame.box_size_wlh,
            frame.box_yaw_rad,
            frame.box_velocity,
            frame.box_class,
            speed > MOVING_SPEED_MPS,
            frame.box_occlusion,
            self._tracks,
            self._state,
            self._class_logit,
            self._constants,
            self._ghost_floats,
            self._ghost_ints,
            self._ghost_constants,
        )
        return Boxes.trusted(
            frame=np.zeros(len(yaw), dtype=np.int64),
            translation=translation,
            size_wlh=size_wlh,
            yaw=yaw,
            velocity=velocity,
            class_id=class_id,
            attribute=attribute,
            score=score,
        )


@numba.njit(cache=True)
def emulate_frame(
    rng,
    elapsed,
    rho_per_frame,
    box_track,
    box_center,
    box_size_wlh,
    box_yaw,
    box_velocity,
    box_class,
    box_moving,
    box_occlusion,
    previous_tracks,
    previous_state,
    class_logit,
    constants,
    ghost_floats,
    ghost_ints,
    ghost_constants,
):
    """One frame's detections: the tracks' detections (detected rows, in the frame's order)
    then the live ghosts'. The frame's boxes come as the clip holds them; the fully hidden
    ones are left out, as ground_truth() leaves them. Returns the new (sorted tracks, their
    states, ghosts) and the detections' (translation, size_wlh, yaw, velocity, class_id,
    attribute, score)."""
    tracks, translation, size_wlh, yaw, velocity, class_id, attribute, occlusion = _visible_rows(
        box_track,
        box_center,
        box_size_wlh,
        box_yaw,
        box_velocity,
        box_class,
        box_moving,
        box_occlusion,
    )
    n = len(tracks)
    rho = rho_per_frame**elapsed
    state = rng.standard_normal((n, 10))  # a new track starts stationary
    continue_states(previous_tracks, previous_state, tracks, state, rho, np.sqrt(1.0 - rho**2))
    order = np.argsort(tracks)
    score_noise = rng.standard_normal(n)
    flip = rng.random(n)
    wrong = rng.random(n)
    errors = np.ascontiguousarray(state[:, 1:].T)
    latent = np.ascontiguousarray(state[:, 0])
    detected, tp_translation, tp_size, tp_yaw, tp_velocity, tp_attribute, tp_score = observe_rows(
        translation,
        size_wlh,
        yaw,
        velocity,
        class_id,
        attribute,
        occlusion,
        class_logit,
        constants,
        latent,
        errors,
        score_noise,
        flip,
        wrong,
        MOVING,
        STOPPED,
    )
    for _ in range(elapsed):  # ghosts are born and die in the skipped frames too
        ghost_floats, ghost_ints = _advance_ghosts(rng, ghost_floats, ghost_ints, ghost_constants)
    ghost_noise = rng.standard_normal(len(ghost_ints))
    detections = _detections(
        np.flatnonzero(detected),
        (tp_translation, tp_size, tp_yaw, tp_velocity, class_id, tp_attribute, tp_score),
        ghost_floats,
        ghost_ints,
        ghost_noise,
        ghost_constants[4],
    )
    return (tracks[order], state[order], ghost_floats, ghost_ints, *detections)


@numba.njit(cache=True)
def _detections(kept, tracked, ghost_floats, ghost_ints, ghost_noise, step_s):
    """The frame's detections: the detected rows of the tracks' boxes (``tracked``:
    translation, size, yaw, velocity, class, attribute, score), then the live ghosts'."""
    translation, size, yaw, velocity, class_id, attribute, score = tracked
    m = len(ghost_ints)
    total = len(kept) + m
    out_translation, out_size = np.empty((total, 3)), np.empty((total, 3))
    out_yaw, out_velocity, out_score = np.empty(total), np.empty((total, 2)), np.empty(total)
    out_class, out_attribute = np.empty(total, np.int64), np.empty(total, np.int64)
    for row, i in enumerate(kept):
        out_translation[row], out_size[row] = translation[i], size[i]
        out_yaw[row], out_velocity[row], out_score[row] = yaw[i], velocity[i], score[i]
        out_class[row], out_attribute[row] = class_id[i], attribute[i]
    for g in range(m):
        row = len(kept) + g
        values, age = ghost_floats[g], ghost_ints[g, 2]
        for k in range(2):  # a ghost drifts at its own velocity
            out_translation[row, k] = values[k] + values[6 + k] * (age * step_s)
            out_velocity[row, k] = values[6 + k]
        out_translation[row, 2] = values[4] / 2.0
        out_size[row] = values[2:5]
        out_yaw[row] = values[5]
        out_class[row], out_attribute[row] = ghost_ints[g, 0], ghost_ints[g, 1]
        out_score[row] = 1.0 / (1.0 + math.exp(-(values[8] + 0.2 * ghost_noise[g])))
    return out_translation, out_size, out_yaw, out_velocity, out_class, out_attribute, out_score


@numba.njit(cache=True)
def _visible_rows(track, center, size_wlh, yaw, velocity, vehicle_class, moving, occlusion):
    """ground_truth()'s rows of a one-frame clip, in float64: the boxes with LiDAR points."""
    rows = np.flatnonzero(occlusion < NO_POINTS_OCCLUSION)
    n = len(rows)
    out_track, out_class = np.empty(n, np.int64), np.empty(n, np.int64)
    out_attribute, out_occlusion = np.empty(n, np.int64), np.empty(n)
    out_center, out_size = np.empty((n, 3)), np.empty((n, 3))
    out_yaw, out_velocity = np.empty(n), np.empty((n, 2))
    for row in range(n):
        i = rows[row]
        out_track[row], out_class[row] = track[i], vehicle_class[i]
        out_attribute[row] = MOVING if moving[i] else STOPPED
        out_occlusion[row], out_yaw[row] = occlusion[i], yaw[i]
        for k in range(3):
            out_center[row, k], out_size[row, k] = center[i, k], size_wlh[i, k]
        out_velocity[row, 0], out_velocity[row, 1] = velocity[i, 0], velocity[i, 1]
    return (
        out_track,
        out_center,
        out_size,
        out_yaw,
        out_velocity,
        out_class,
        out_attribute,
        (out_occlusion),
    )


@numba.njit(cache=True)
def _advance_ghosts(rng, ghost_floats, ghost_ints, ghost_constants):
    """One frame of the ghost tracks: age the live ones, drop the dead, add the born."""
    births_per_frame, lifetime_frames, fp_offset, noise_std = ghost_constants[:4]
    ghost_ints[:, 2] += 1
    alive = ghost_ints[:, 2] < ghost_ints[:, 3]
    born = rng.poisson(births_per_frame)
    if born == 0 and alive.all():  # the common case: nothing born, nothing died
        return ghost_floats, ghost_ints
    life = rng.exponential(lifetime_frames, born)
    # the new ghosts' draws, array by array as the numpy formulation drew them
    class_draw = rng.random(born)
    radius = 50.0 * np.sqrt(rng.random(born))
    angle = rng.uniform(-np.pi, np.pi, born)
    size_noise = rng.standard_normal((born, 3))
    yaw = rng.uniform(-np.pi, np.pi, born)
    velocity = rng.normal(0.0, 3.0, (born, 2))
    score_logit = fp_offset + noise_std * rng.standard_normal(born)
    attribute = rng.integers(1, 3, born)
    keep = np.flatnonzero(alive)
    floats = np.empty((len(keep) + born, GHOST_FLOATS))
    ints = np.empty((len(keep) + born, GHOST_INTS), np.int64)
    floats[: len(keep)], ints[: len(keep)] = ghost_floats[keep], ghost_ints[keep]
    for b in range(born):
        row = len(keep) + b
        ghost_class = np.searchsorted(GHOST_CLASS_CDF, class_draw[b], side="right")
        floats[row, 0] = radius[b] * math.cos(angle[b])
        floats[row, 1] = radius[b] * math.sin(angle[b])
        for k in range(3):
            floats[row, 2 + k] = MEAN_WLH[ghost_class, k] * math.exp(0.1 * size_noise[b, k])
        floats[row, 5] = yaw[b]
        floats[row, 6:8] = velocity[b]
        floats[row, 8] = score_logit[b]
        ints[row, 0], ints[row, 1], ints[row, 2] = ghost_class, attribute[b], 0
        ints[row, 3] = max(1, int(math.ceil(life[b])))
    return floats, ints
