"""Detector emulators: emulated detections from the traffic world's ground truth.

A real BEV detector needs a GPU, nuScenes and weights; an emulator reproduces its error
statistics on SUMO's ground truth instead, with parameters calibrated to the model's
published figures (enead.perception.calibration). Everything it outputs is emulated.

The error model, per ground-truth box in frame f of track k:

- detected with probability sigmoid(base + distance * d / 50 m + occlusion * o + class
  offset + condition offset(condition, severity)); the decision uses a latent Gaussian that
  follows an AR(1) process along the track (correlation time ``detection.correlation_s``), so
  misses come in runs as real detectors' do;
- the detection's centre is off by a radial error of std ``translation_m + translation_per_m *
  d`` (depth is what cameras get wrong) and a tangential one ``lateral_ratio`` times that;
  sizes by a log-normal factor, yaw by a Gaussian plus an occasional flip by pi (drawn per
  frame), velocity by a Gaussian, the attribute by a wrong label now and then; the continuous
  errors follow AR(1) processes along the track (``errors.correlation_s``) and all scale with
  the condition;
- its score is sigmoid(tp_offset + tp_quality * detection logit + noise): easy boxes score
  higher, as calibrated detectors do;
- false positives appear as short-lived ghost tracks (Poisson births, exponential lifetimes)
  within the sensor range, with lower scores.

Stochastic and seeded: the same (seed, model, clip) gives the same detections.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from enead.config.schemas import spec
from enead.perception.error_model import error_constants, observe_rows
from enead.perception.nds import ATTRIBUTES, VEHICLE_CLASSES, Boxes
from enead.world.clip import Clip
from enead.world.config import CONDITIONS

MOVING_SPEED_MPS = 0.5  # nuScenes' vehicle.moving vs vehicle.stopped
MOVING, STOPPED = ATTRIBUTES.index("vehicle.moving"), ATTRIBUTES.index("vehicle.stopped")
NO_POINTS_OCCLUSION = 0.999  # fully hidden boxes have no LiDAR points: the devkit drops them
GHOST_CLASS_SHARES = (0.8, 0.12, 0.08)  # car, truck, bus
GHOST_CLASS_CDF = np.cumsum(GHOST_CLASS_SHARES) / np.cumsum(GHOST_CLASS_SHARES)[-1]
CLASS_MEAN_WLH = {
    "car": (1.95, 4.61, 1.72),
    "truck": (2.46, 6.74, 2.73),
    "bus": (2.94, 11.19, 3.47),
}  # nuScenes class means (docs/world.md)


@dataclass
class DetectionParams:
    base_logit: float = spec(3.0, help="detection logit of an unoccluded box at the ego")
    distance_logit: float = spec(-2.0, help="logit change from 0 to 50 m", max=5.0)
    occlusion_logit: float = spec(-4.0, help="logit change from visible to fully hidden", max=5.0)
    class_logit: dict[str, float] = spec(
        {"car": 0.0, "truck": -0.3, "bus": 0.0}, help="logit offset per class"
    )
    correlation_s: float = spec(
        0.4, help="correlation time of misses along a track", unit="s", exclusive_min=0.0, max=60.0
    )


@dataclass
class ErrorParams:
    translation_m: float = spec(0.15, help="radial centre error std at the ego", unit="m", min=0.0)
    translation_per_m: float = spec(0.01, help="growth of that std per metre of distance", min=0.0)
    lateral_ratio: float = spec(0.5, help="tangential / radial error std", min=0.0, max=5.0)
    size_log_std: float = spec(0.15, help="std of the log size factor per dimension", min=0.0)
    yaw_std_rad: float = spec(0.1, help="yaw error std", unit="rad", min=0.0)
    yaw_flip_prob: float = spec(
        0.02, help="probability of a heading flipped by pi", min=0.0, max=1.0
    )
    velocity_std_mps: float = spec(0.3, help="velocity error std per axis", unit="m/s", min=0.0)
    attribute_error_prob: float = spec(
        0.1, help="probability of a wrong attribute", min=0.0, max=1.0
    )
    correlation_s: float = spec(
        1.0,
        help="correlation time of the errors along a track",
        unit="s",
        exclusive_min=0.0,
        max=60.0,
    )


@dataclass
class ScoreParams:
    tp_offset: float = spec(0.0, help="score logit of a detected box at detection logit 0")
    tp_quality: float = spec(0.6, help="score logit per unit of detection logit")
    fp_offset: float = spec(-1.5, help="score logit of a false positive")
    noise_std: float = spec(0.8, help="std of the score logit noise", min=0.0)


@dataclass
class FalsePositiveParams:
    rate_per_frame: float = spec(0.5, help="ghost tracks born per frame (Poisson)", min=0.0)
    lifetime_s: float = spec(
        0.3, help="mean ghost lifetime (exponential)", unit="s", exclusive_min=0.0
    )


@dataclass
class ConditionEffect:
    """How one condition changes the detector, at severity 1, 2 and 3."""

    detection_logit: list[float] = spec([0.0, 0.0, 0.0], help="logit offset per severity")
    error_scale: list[float] = spec(
        [1.0, 1.0, 1.0], help="error std factor per severity", exclusive_min=0.0
    )
    false_positive_scale: list[float] = spec(
        [1.0, 1.0, 1.0], help="false-positive rate factor per severity", min=0.0
    )

    def __post_init__(self) -> None:
        for name in ("detection_logit", "error_scale", "false_positive_scale"):
            if len(getattr(self, name)) != 3:
                raise ValueError(f"{name}: expected 3 values (severity 1, 2, 3)")


@dataclass
class EmulatorParams:
    detection: DetectionParams = spec(DetectionParams(), help="detection probability")
    errors: ErrorParams = spec(ErrorParams(), help="errors of detected boxes")
    scores: ScoreParams = spec(ScoreParams(), help="detection scores")
    false_positives: FalsePositiveParams = spec(FalsePositiveParams(), help="ghost detections")
    conditions: dict[str, ConditionEffect] = spec({}, help="condition -> effect (clear: none)")

    def __post_init__(self) -> None:
        unknown = sorted(set(self.conditions) - set(CONDITIONS))
        if unknown:
            raise ValueError(
                f"conditions: unknown condition {unknown[0]!r}; allowed: {list(CONDITIONS)}"
            )

    def effect(self, condition: str, severity: int) -> tuple[float, float, float]:
        """(logit offset, error scale, false-positive scale) of a condition."""
        if condition not in CONDITIONS:
            raise ValueError(f"unknown condition {condition!r}; allowed: {list(CONDITIONS)}")
        if condition == "clear" or condition not in self.conditions:
            return 0.0, 1.0, 1.0
        if severity not in (1, 2, 3):
            raise ValueError(f"severity {severity} for {condition!r}: allowed 1, 2, 3")
        effect = self.conditions[condition]
        i = severity - 1
        return (effect.detection_logit[i], effect.error_scale[i], effect.false_positive_scale[i])


def ground_truth(clip: Clip) -> Boxes:
    """The clip's boxes as evaluation ground truth (fully hidden boxes left out)."""
    keep = clip.box_occlusion < NO_POINTS_OCCLUSION
    if clip.frames == 1:  # the closed loop's snapshots
        frame = np.zeros(np.count_nonzero(keep), dtype=np.int64)
    else:
        frame = np.repeat(np.arange(clip.frames), np.diff(clip.frame_box_start))[keep]
    speed = np.hypot(clip.box_velocity[keep, 0], clip.box_velocity[keep, 1])
    # the clip's rows are in frame order and SUMO's values finite: Boxes' checks, which
    # cost more than this function in the closed loop, have nothing to find
    return Boxes.trusted(
        frame=frame,
        translation=clip.box_center[keep].astype(float),
        size_wlh=clip.box_size_wlh[keep].astype(float),
        yaw=clip.box_yaw_rad[keep].astype(float),
        velocity=clip.box_velocity[keep].astype(float),
        class_id=clip.box_class[keep].astype(int),
        attribute=np.where(speed > MOVING_SPEED_MPS, MOVING, STOPPED),
        score=np.full(len(frame), -1.0),
    )


def _ar1(rng: np.random.Generator, channels: int, tracks: int, frames: int, rho: float) -> NDArray:
    """``channels`` independent stationary AR(1) N(0, 1) processes on a (track, frame) grid."""
    # scipy.signal costs about a second to import: only the whole-clip emulation needs it,
    # not the closed loop nor a run that stops at its config check
    from scipy.signal import lfilter

    noise = rng.standard_normal((channels, tracks, frames))
    if rho <= 0.0:
        return noise
    noise[:, :, 0] /= np.sqrt(1.0 - rho * rho)  # so that every step is N(0, 1)
    return lfilter([np.sqrt(1.0 - rho * rho)], [1.0, -rho], noise, axis=2)


def _sigmoid(x: NDArray) -> NDArray:
    return 1.0 / (1.0 + np.exp(-x))


def emulate(
    clip: Clip,
    condition: str,
    severity: int,
    params: EmulatorParams,
    rng: np.random.Generator,
    step_s: float = 0.05,
    *,
    return_detected: bool = False,
) -> Boxes | tuple[Boxes, NDArray]:
    """Emulated detections for every frame of ``clip`` (frame indices as in the clip).

    With ``return_detected`` also the mask of the ground-truth rows (of
    :func:`ground_truth`) that were detected.
    """
    gt = ground_truth(clip)
    visible = clip.box_occlusion < NO_POINTS_OCCLUSION  # the rows ground_truth() kept
    effect = params.effect(condition, severity)
    tracks, track_row = np.unique(clip.box_track[visible], return_inverse=True)
    n_tracks, frames = len(tracks), clip.frames
    rho_detect, rho_error = ar1_coefficients(params, step_s)
    detect_latent = _ar1(rng, 1, n_tracks, frames, rho_detect)[0, track_row, gt.frame]
    # channels: 0-1 centre, 2-4 size, 5 unused (kept so the random streams, and with them
    # the fitted parameters' check figures, stay as fitted), 6 yaw, 7-8 velocity
    errors = _ar1(rng, 9, n_tracks, frames, rho_error)[:, track_row, gt.frame]
    draws = _Draws(
        detect_latent,
        errors,
        score_noise=rng.standard_normal(len(gt)),
        flip=rng.random(len(gt)),
        wrong=rng.random(len(gt)),
    )
    tp, detected = _observe(gt, clip.box_occlusion[visible].astype(float), draws, params, effect)
    fp = _ghosts(rng, frames, params, effect[2], step_s)
    detections = Boxes.concat([tp, fp])
    return (detections, detected) if return_detected else detections


def ar1_coefficients(params: EmulatorParams, step_s: float) -> tuple[float, float]:
    """AR(1) coefficients per frame of the misses and of the continuous errors."""
    return (
        float(np.exp(-step_s / params.detection.correlation_s)),
        float(np.exp(-step_s / params.errors.correlation_s)),
    )


@dataclass
class _Draws:
    """The random numbers behind one set of ground-truth rows' detections."""

    detect_latent: NDArray  # (n,) N(0, 1), AR(1) along each track
    errors: NDArray  # (9, n) N(0, 1), AR(1) along each track
    score_noise: NDArray  # (n,) N(0, 1)
    flip: NDArray  # (n,) U(0, 1)
    wrong: NDArray  # (n,) U(0, 1)


def model_constants(params: EmulatorParams, effect: tuple) -> tuple[NDArray, NDArray]:
    """(logit offset per class, the error model's constants) for one condition's effect."""
    class_logit = np.array([params.detection.class_logit.get(c, 0.0) for c in VEHICLE_CLASSES])
    return class_logit, error_constants(params, effect)


def _observe(
    gt: Boxes,
    occlusion: NDArray,
    draws: _Draws,
    params: EmulatorParams,
    effect: tuple[float, float, float],
    constants: tuple[NDArray, NDArray] | None = None,
) -> tuple[Boxes, NDArray]:
    """The detections of ground-truth rows, given their draws; (true positives, detected).

    The error model itself (a compiled loop, enead.perception.error_model), shared by the
    whole-clip emulator and the streaming one; ``constants``: model_constants(params,
    effect), computed once by a caller that observes many frames.
    """
    class_logit, constants = constants or model_constants(params, effect)
    detected, translation, size, yaw, velocity, attribute, score = observe_rows(
        np.ascontiguousarray(gt.translation, dtype=np.float64),
        np.ascontiguousarray(gt.size_wlh, dtype=np.float64),
        np.ascontiguousarray(gt.yaw, dtype=np.float64),
        np.ascontiguousarray(gt.velocity, dtype=np.float64),
        np.ascontiguousarray(gt.class_id, dtype=np.int64),
        np.ascontiguousarray(gt.attribute, dtype=np.int64),
        np.ascontiguousarray(occlusion, dtype=np.float64),
        class_logit,
        constants,
        np.ascontiguousarray(draws.detect_latent, dtype=np.float64),
        np.ascontiguousarray(draws.errors, dtype=np.float64),
        np.ascontiguousarray(draws.score_noise, dtype=np.float64),
        np.ascontiguousarray(draws.flip, dtype=np.float64),
        np.ascontiguousarray(draws.wrong, dtype=np.float64),
        MOVING,
        STOPPED,
    )
    tp = Boxes.trusted(
        frame=gt.frame[detected],
        translation=translation[detected],
        size_wlh=size[detected],
        yaw=yaw[detected],
        velocity=velocity[detected],
        class_id=gt.class_id[detected],
        attribute=attribute[detected],
        score=score[detected],
    )
    return tp, detected


def _ghost_draws(rng: np.random.Generator, n: int, params: EmulatorParams) -> dict[str, NDArray]:
    """Class, place, size, heading, velocity, score logit and attribute of ``n`` new ghosts."""
    # rng.choice(3, n, p=GHOST_CLASS_SHARES), as numpy computes it, without its checks
    class_id = np.searchsorted(GHOST_CLASS_CDF, rng.random(n), side="right")
    radius = 50.0 * np.sqrt(rng.random(n))
    angle = rng.uniform(-np.pi, np.pi, n)
    centre = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    wlh = np.array([CLASS_MEAN_WLH[name] for name in VEHICLE_CLASSES])[class_id]
    wlh = wlh * np.exp(0.1 * rng.standard_normal((n, 3)))
    yaw = rng.uniform(-np.pi, np.pi, n)
    velocity = rng.normal(0.0, 3.0, (n, 2))
    score_logit = params.scores.fp_offset + params.scores.noise_std * rng.standard_normal(n)
    attribute = rng.integers(1, 3, n)
    return {
        "class_id": class_id,
        "centre": centre,
        "wlh": wlh,
        "yaw": yaw,
        "velocity": velocity,
        "score_logit": score_logit,
        "attribute": attribute,
    }


def _ghost_boxes(
    rng: np.random.Generator,
    ghosts: dict[str, NDArray],
    which: NDArray,
    frame: NDArray,
    age: NDArray,
    step_s: float,
) -> Boxes:
    """Boxes of ghosts ``which`` at ``age`` frames after their birth, in frames ``frame``."""
    wlh = ghosts["wlh"][which]
    xy = ghosts["centre"][which] + ghosts["velocity"][which] * (age * step_s)[:, None]
    fields = {
        "frame": frame,
        "translation": np.column_stack([xy, wlh[:, 2] / 2.0]),
        "size_wlh": wlh,
        "yaw": ghosts["yaw"][which],
        "velocity": ghosts["velocity"][which],
        "class_id": ghosts["class_id"][which],
        "attribute": ghosts["attribute"][which],
        "score": _sigmoid(ghosts["score_logit"][which] + 0.2 * rng.standard_normal(len(which))),
    }
    if len(frame) > 1 and (frame[1:] < frame[:-1]).any():  # a whole clip's: sort by frame
        return Boxes(**fields)
    return Boxes.trusted(**fields)


def _ghosts(
    rng: np.random.Generator, frames: int, params: EmulatorParams, scale: float, step_s: float
) -> Boxes:
    """False positives: ghost tracks with Poisson births and exponential lifetimes."""
    fp = params.false_positives
    births = rng.poisson(fp.rate_per_frame * scale, frames)
    start = np.repeat(np.arange(frames), births)
    n = len(start)
    life = np.maximum(1, np.ceil(rng.exponential(fp.lifetime_s / step_s, n))).astype(int)
    ghosts = _ghost_draws(rng, n, params)
    # expand every ghost over its lifetime
    ghost = np.repeat(np.arange(n), life)
    age = np.arange(len(ghost)) - np.repeat(np.cumsum(life) - life, life)
    frame = start[ghost] + age
    keep = frame < frames
    ghost, frame, age = ghost[keep], frame[keep], age[keep]
    return _ghost_boxes(rng, ghosts, ghost, frame, age, step_s)
