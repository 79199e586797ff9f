"""The numpy formulations that EneAD's compiled (numba) loops replaced: the tests' reference.

Copied (bodies unchanged) from the code before the loops were compiled (commit 4e03db5; the
streaming emulator from 22c6e25, before its frame became one compiled step), so a test
can check that a compiled loop gives the numbers the numpy code gave (to 1e-9; exp, sin
and friends may differ in the last bit between numpy's vectorised versions and libm's).
Not a code path of EneAD.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from enead.decision.observation import SLOT_AHEAD, SLOT_LANE, SLOTS, Surroundings
from enead.perception.emulator import (
    NO_POINTS_OCCLUSION,
    EmulatorParams,
    _Draws,
    _ghost_boxes,
    _ghost_draws,
    _observe,
    ar1_coefficients,
    ground_truth,
    model_constants,
)
from enead.perception.error_model import continue_states
from enead.perception.nds import ATTRIBUTES, BOX_FIELDS, VEHICLE_CLASSES, Boxes
from enead.perception.tracking import TrackingSettings
from enead.world.clip import Clip


def wrap_angle(angle: NDArray) -> NDArray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def to_axes(v: NDArray, heading: NDArray | float) -> NDArray:
    """Vectors (n, 2) expressed in axes turned by ``heading`` (scalar or (n,)): global axes
    into an ego's with the ego's heading, an ego's back into global ones with minus it."""
    cos, sin = np.cos(heading), np.sin(heading)
    return np.stack([cos * v[:, 0] + sin * v[:, 1], -sin * v[:, 0] + cos * v[:, 1]], axis=-1)


def to_ego_frame(
    ego_xy: NDArray,
    ego_heading: NDArray | float,
    front_xy: NDArray,
    heading: NDArray,
    length: NDArray,
    speed: NDArray,
    lateral_speed: NDArray,
) -> tuple[NDArray, NDArray, NDArray]:
    """(centre xy, yaw, velocity xy) of n vehicles in the ego frame.

    ``ego_xy`` (2,) or (n, 2) and ``ego_heading`` scalar or (n,): each vehicle may come with
    its own frame's ego pose. SUMO gives front-bumper positions; the centre lies half a length
    behind along the heading. The velocity is the vehicle's own (not relative to the ego),
    expressed in the ego's axes, as in nuScenes' ego-frame boxes.
    """
    direction = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    normal = np.stack([-direction[..., 1], direction[..., 0]], axis=-1)
    centre = front_xy - 0.5 * np.asarray(length)[:, None] * direction
    velocity = np.asarray(speed)[:, None] * direction + np.asarray(lateral_speed)[:, None] * normal
    return (
        to_axes(centre - np.asarray(ego_xy), ego_heading),
        wrap_angle(heading - ego_heading),
        to_axes(velocity, ego_heading),
    )


def box_corners(centre: NDArray, yaw: NDArray, length: NDArray, width: NDArray) -> NDArray:
    """(..., 4, 2) footprint corners of boxes (centre (..., 2), yaw, length, width (...,))."""
    signs = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, -1.0], [-1.0, 1.0]])
    local = signs * np.stack([length, width], axis=-1)[..., None, :] / 2.0
    cos, sin = np.cos(yaw)[..., None], np.sin(yaw)[..., None]
    x = local[..., 0] * cos - local[..., 1] * sin
    y = local[..., 0] * sin + local[..., 1] * cos
    return centre[..., None, :] + np.stack([x, y], axis=-1)


def occlusion(
    centre: NDArray,
    yaw: NDArray,
    size_lwh: NDArray,
    valid: NDArray,
    sensor_height_m: float,
    rays: int = 24,
) -> NDArray:
    """Hidden share of each box, batched over frames.

    centre (F, B, 2), yaw (F, B), size_lwh (F, B, 3) and valid (F, B) hold up to B boxes per
    frame (padding marked invalid); returns (F, B), 0 where invalid.
    """
    frames, boxes = valid.shape
    if boxes == 0:
        return np.zeros((frames, 0))
    length, width, height = size_lwh[..., 0], size_lwh[..., 1], size_lwh[..., 2]
    corners = box_corners(centre, yaw, length, width)  # (F, B, 4, 2)
    bearing = np.arctan2(centre[..., 1], centre[..., 0])  # (F, B)
    corner_bearing = np.arctan2(corners[..., 1], corners[..., 0])  # (F, B, 4)
    near = np.linalg.norm(corners, axis=-1).min(axis=-1)  # nearest point of each box
    distance = np.linalg.norm(centre, axis=-1)

    # each target's rays, as bearings relative to the target's own centre bearing
    relative = wrap_angle(corner_bearing - bearing[..., None])  # (F, B, 4)
    low, high = relative.min(axis=-1), relative.max(axis=-1)
    fractions = (np.arange(rays) + 0.5) / rays
    ray_offset = low[..., None] + (high - low)[..., None] * fractions  # (F, B, R)

    # every occluder's extent relative to every target's centre bearing: (F, target, occluder, 4)
    occluder_relative = wrap_angle(corner_bearing[:, None, :, :] - bearing[:, :, None, None])
    o_low, o_high = occluder_relative.min(axis=-1), occluder_relative.max(axis=-1)
    spans_behind = (o_high - o_low) > np.pi  # extent wraps around: not in front of the target
    covers = (ray_offset[:, :, :, None] >= o_low[:, :, None, :]) & (
        ray_offset[:, :, :, None] <= o_high[:, :, None, :]
    )  # (F, target, ray, occluder)

    # the sight line over an occluder's roof, at the target's distance
    shadow = sensor_height_m + (height[:, None, :] - sensor_height_m) * (
        distance[:, :, None] / np.maximum(near[:, None, :], 1e-3)
    )
    hidden_height = np.clip(shadow / np.maximum(height[:, :, None], 1e-3), 0.0, 1.0)
    in_front = (distance[:, None, :] < distance[:, :, None]) & ~spans_behind
    pair = valid[:, :, None] & valid[:, None, :] & in_front
    pair &= ~np.eye(boxes, dtype=bool)[None]
    hidden = np.where(covers & pair[:, :, None, :], hidden_height[:, :, None, :], 0.0)
    share = hidden.max(axis=-1).mean(axis=-1)  # worst occluder per ray, averaged over rays
    return np.where(valid, share, 0.0)


def clip_occlusion(
    frame_of: NDArray,
    frames: int,
    centre: NDArray,
    yaw: NDArray,
    size_lwh: NDArray,
    sensor,
    chunk: int = 128,
) -> NDArray:
    """Occlusion of every box, padded per frame and computed in chunks of frames."""
    counts = np.bincount(frame_of, minlength=frames)
    if counts.sum() == 0:
        return np.zeros(0)
    if frames == 1:  # one frame needs no padding (the closed loop's snapshots)
        valid = np.ones((1, len(frame_of)), dtype=bool)
        return occlusion(
            centre[None], yaw[None], size_lwh[None], valid, sensor.height_m, sensor.occlusion_rays
        )[0]
    width = int(counts.max())
    order_in_frame = np.arange(len(frame_of)) - np.repeat(np.cumsum(counts) - counts, counts)
    result = np.zeros(len(frame_of))
    for first in range(0, frames, chunk):
        rows = (frame_of >= first) & (frame_of < first + chunk)
        if not rows.any():
            continue
        f, k = frame_of[rows] - first, order_in_frame[rows]
        n = min(chunk, frames - first)
        pad_centre = np.zeros((n, width, 2))
        pad_yaw = np.zeros((n, width))
        pad_size = np.ones((n, width, 3))
        valid = np.zeros((n, width), dtype=bool)
        pad_centre[f, k], pad_yaw[f, k], pad_size[f, k], valid[f, k] = (
            centre[rows],
            yaw[rows],
            size_lwh[rows],
            True,
        )
        shares = occlusion(
            pad_centre, pad_yaw, pad_size, valid, sensor.height_m, sensor.occlusion_rays
        )
        result[rows] = shares[f, k]
    return result


def _sigmoid(x: NDArray) -> NDArray:
    return 1.0 / (1.0 + np.exp(-x))


def _norm_cdf(x: NDArray) -> NDArray:
    from scipy.special import ndtr

    return ndtr(x)


def observe(
    gt: Boxes,
    occlusion: NDArray,
    draws: _Draws,
    params: EmulatorParams,
    effect: tuple[float, float, float],
) -> tuple[Boxes, NDArray]:
    """The detections of ground-truth rows, given their draws; (true positives, detected).

    The error model itself, shared by the whole-clip emulator and the streaming one.
    """
    logit_offset, error_scale, _ = effect
    d = params.detection
    distance = np.hypot(gt.translation[:, 0], gt.translation[:, 1])
    class_offset = np.array([d.class_logit.get(name, 0.0) for name in VEHICLE_CLASSES])
    logit = (
        d.base_logit
        + d.distance_logit * distance / 50.0
        + d.occlusion_logit * occlusion
        + class_offset[gt.class_id]
        + logit_offset
    )
    detected = _norm_cdf(draws.detect_latent) < _sigmoid(logit)

    e, errors = params.errors, draws.errors
    radial_std = (e.translation_m + e.translation_per_m * distance) * error_scale
    radial_dir = gt.translation[:, :2] / np.maximum(distance, 1e-6)[:, None]
    tangent_dir = np.column_stack([-radial_dir[:, 1], radial_dir[:, 0]])
    offset = (
        radial_dir * (radial_std * errors[0])[:, None]
        + tangent_dir * (e.lateral_ratio * radial_std * errors[1])[:, None]
    )
    translation = gt.translation.copy()
    translation[:, :2] += offset
    size = gt.size_wlh * np.exp(e.size_log_std * error_scale * errors[2:5].T)
    # flips are drawn per frame: rare events, and drawn independently they average out
    # (AR(1)-correlated flips would make mAOE depend on a handful of long flipped runs)
    flip = draws.flip < e.yaw_flip_prob
    yaw = gt.yaw + e.yaw_std_rad * error_scale * errors[6] + np.where(flip, np.pi, 0.0)
    yaw = (yaw + np.pi) % (2 * np.pi) - np.pi
    velocity = gt.velocity + e.velocity_std_mps * error_scale * errors[7:9].T
    wrong = draws.wrong < e.attribute_error_prob
    other = np.where(
        gt.attribute == ATTRIBUTES.index("vehicle.moving"),
        ATTRIBUTES.index("vehicle.stopped"),
        ATTRIBUTES.index("vehicle.moving"),
    )
    attribute = np.where(wrong, other, gt.attribute)
    s = params.scores
    score = _sigmoid(s.tp_offset + s.tp_quality * logit + s.noise_std * draws.score_noise)
    tp = Boxes(
        gt.frame[detected],
        translation[detected],
        size[detected],
        yaw[detected],
        velocity[detected],
        gt.class_id[detected],
        attribute[detected],
        score[detected],
    )
    return tp, detected


def to_global(
    xy: NDArray, velocity: NDArray, ego_xy: NDArray, heading_rad: NDArray | float
) -> tuple[NDArray, NDArray]:
    """Ego-frame positions and velocities (x forward, y left) into global axes; the ego's
    pose is one pose or one per row."""
    return ego_xy + to_axes(xy, -heading_rad), to_axes(velocity, -heading_rad)


def to_ego(
    xy: NDArray, velocity: NDArray, ego_xy: NDArray, heading_rad: float
) -> tuple[NDArray, NDArray]:
    """Global positions and velocities into the ego frame of pose (``ego_xy``, heading)."""
    return to_axes(xy - ego_xy, heading_rad), to_axes(velocity, heading_rad)


def mutual_nearest(distance: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Mutual nearest neighbours in a batch of (previous x next) distance tables.

    ``distance`` has shape (batch, previous, next), ``inf`` where a pair may not link. Returns
    (batch, previous, next) indices of the pairs where each is the other's nearest.
    """
    if distance.shape[1] == 0 or distance.shape[2] == 0:
        empty = np.zeros(0, dtype=int)
        return empty, empty, empty
    best_next = np.argmin(distance, axis=2)  # for each previous
    best_prev = np.argmin(distance, axis=1)  # for each next
    batch, previous = np.nonzero(
        np.isfinite(np.take_along_axis(distance, best_next[:, :, None], axis=2)[:, :, 0])
    )
    following = best_next[batch, previous]
    mutual = best_prev[batch, following] == previous
    return batch[mutual], previous[mutual], following[mutual]


class ObjectTracker:
    """Tracks with coasting over per-frame detections; see the module docstring."""

    def __init__(self, settings: TrackingSettings) -> None:
        self.settings = settings
        self._tracks: Boxes | None = None  # global xy / velocity / yaw; ``frame`` unused
        self._seen_s = np.zeros(0)  # time each track was last detected
        self._time_s: float | None = None

    def __len__(self) -> int:
        return 0 if self._tracks is None else len(self._tracks)

    def update(
        self, detections: Boxes, time_s: float, ego_xy: NDArray, ego_heading_rad: float
    ) -> Boxes:
        """The live tracks (frame index 0, ego frame) after this frame's detections."""
        ego_xy = np.asarray(ego_xy, dtype=float)
        xy, velocity = to_global(
            detections.translation[:, :2], detections.velocity, ego_xy, ego_heading_rad
        )
        measured = _replace(
            detections, xy, velocity, detections.yaw + ego_heading_rad, detections.translation
        )
        if self._tracks is None or self.settings.coast_s <= 0.0:
            tracks, seen = measured, np.full(len(measured), time_s)
        else:
            tracks, seen = self._link(measured, time_s)
        self._tracks, self._seen_s, self._time_s = tracks, seen, time_s
        out_xy, out_velocity = to_ego(
            tracks.translation[:, :2], tracks.velocity, ego_xy, ego_heading_rad
        )
        yaw = wrap_angle(tracks.yaw - ego_heading_rad)
        out = _replace(tracks, out_xy, out_velocity, yaw, tracks.translation)
        out.frame = np.zeros(len(out), dtype=int)
        return out

    def _link(self, measured: Boxes, time_s: float) -> tuple[Boxes, NDArray]:
        previous = self._tracks
        dt = time_s - self._time_s
        predicted_xy = previous.translation[:, :2] + previous.velocity * dt
        distance = np.hypot(
            predicted_xy[:, None, 0] - measured.translation[None, :, 0],
            predicted_xy[:, None, 1] - measured.translation[None, :, 1],
        )
        allowed = (previous.class_id[:, None] == measured.class_id[None, :]) & (
            distance < self.settings.gate_m
        )
        _, linked, _ = mutual_nearest(np.where(allowed, distance, np.inf)[None])
        coasting = np.ones(len(previous), dtype=bool)
        coasting[linked] = False
        # a linked track takes its detection's state; the others coast while young enough
        coasting &= time_s - self._seen_s <= self.settings.coast_s + 1e-9
        coasted = previous.select(coasting)
        coasted.translation[:, :2] = predicted_xy[coasting]
        tracks = Boxes.concat([measured, coasted])
        seen = np.concatenate([np.full(len(measured), time_s), self._seen_s[coasting]])
        return tracks, seen


def _replace(
    boxes: Boxes, xy: NDArray, velocity: NDArray, yaw: NDArray, translation: NDArray
) -> Boxes:
    """``boxes`` with new planar positions, velocities and yaws (height kept)."""
    fields = {name: getattr(boxes, name) for name in BOX_FIELDS}
    fields["translation"] = np.column_stack([xy, translation[:, 2]])
    fields["velocity"] = velocity.reshape(-1, 2)
    fields["yaw"] = yaw
    return Boxes.trusted(**fields)


def surroundings(
    xy: NDArray,
    length_m: NDArray,
    velocity_x_mps: NDArray,
    ego_speed_mps: float,
    ego_length_m: float,
    ego_lateral_offset_m: float,
    lane_width_m: float,
) -> Surroundings:
    """The six slots from boxes (ego frame: x forward, y left) of one frame."""
    lateral = xy[:, 1] + ego_lateral_offset_m
    lane = np.rint(lateral / lane_width_m).astype(int)
    ahead = xy[:, 0] >= 0.0
    gap = np.where(
        ahead,
        xy[:, 0] - length_m / 2.0 - ego_length_m / 2.0,
        xy[:, 0] + length_m / 2.0 + ego_length_m / 2.0,
    )
    # slot of each box (lane +1/0/-1 x ahead/behind); the nearest along x wins its slot
    slot = np.where(np.abs(lane) <= 1, (1 - lane) * 2 + (~ahead), len(SLOTS))
    order = np.lexsort((np.abs(xy[:, 0]), slot))
    slots_sorted, first = np.unique(slot[order], return_index=True)
    index = np.full(len(SLOTS) + 1, -1)
    index[slots_sorted] = order[first]
    index = index[: len(SLOTS)]
    present = index >= 0
    gaps = np.where(SLOT_AHEAD, np.inf, -np.inf)
    gaps[present] = gap[index[present]]
    present = index >= 0
    relative = np.zeros(len(SLOTS))
    lateral_slot = np.asarray(SLOT_LANE, dtype=float) * lane_width_m
    relative[present] = velocity_x_mps[index[present]] - ego_speed_mps
    lateral_slot[present] = lateral[index[present]]
    return Surroundings(index, gaps, relative, lateral_slot)


class StreamingEmulator:
    """The same error model, one frame at a time, for closed-loop driving.

    A policy changes the ego's path, so the future ground truth is unknown and the
    whole-clip :func:`emulate` cannot be used. This keeps each track's AR(1) state (one
    latent for misses, nine for the errors) from frame to frame, and the live ghost tracks,
    and emits the detections of each new frame: the recurrence of :func:`_ar1`, step by
    step. A track that leaves the sensor's range and returns starts a fresh state. The
    random stream differs from :func:`emulate`'s, the statistics do not (tested).
    """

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
        self._constants = model_constants(params, self.effect)
        rho_detect, rho_error = ar1_coefficients(params, step_s)
        self._rho = np.array([rho_detect] + [rho_error] * 9)
        self._tracks = np.zeros(0, dtype=np.int64)  # sorted ids of the last frame's tracks
        self._state = np.zeros((0, 10))
        self._ghosts = _ghost_draws(rng, 0, params)
        self._ghost_age = np.zeros(0, dtype=int)  # frames since birth; alive while < life
        self._ghost_life = np.zeros(0, dtype=int)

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
        rho = self._rho**elapsed
        gt = ground_truth(frame)
        visible = frame.box_occlusion < NO_POINTS_OCCLUSION
        tracks = frame.box_track[visible].astype(np.int64)
        state = self.rng.standard_normal((len(tracks), 10))  # a new track starts stationary
        continue_states(self._tracks, self._state, tracks, state, rho, np.sqrt(1.0 - rho**2))
        order = np.argsort(tracks)
        self._tracks, self._state = tracks[order], state[order]
        draws = _Draws(
            state[:, 0],
            state[:, 1:].T,
            score_noise=self.rng.standard_normal(len(gt)),
            flip=self.rng.random(len(gt)),
            wrong=self.rng.random(len(gt)),
        )
        occlusion = frame.box_occlusion[visible].astype(float)
        tp, _ = _observe(gt, occlusion, draws, self.params, self.effect, self._constants)
        for _ in range(elapsed - 1):  # ghosts are born and die in the skipped frames too
            self._advance_ghosts()
        self._advance_ghosts()
        age = self._ghost_age
        ghosts = _ghost_boxes(
            self.rng, self._ghosts, np.arange(len(age)), np.zeros(len(age), int), age, self.step_s
        )
        return Boxes.concat([tp, ghosts])

    def _advance_ghosts(self) -> None:
        """One frame of the ghost tracks: age the live ones, drop the dead, add the born."""
        fp = self.params.false_positives
        age = self._ghost_age + 1
        alive = age < self._ghost_life
        born = int(self.rng.poisson(fp.rate_per_frame * self.effect[2]))
        if born == 0 and alive.all():  # the common case: nothing born, nothing died
            self._ghost_age = age
            return
        life = np.maximum(1, np.ceil(self.rng.exponential(fp.lifetime_s / self.step_s, born)))
        new = _ghost_draws(self.rng, born, self.params)
        self._ghosts = {k: np.concatenate([v[alive], new[k]]) for k, v in self._ghosts.items()}
        self._ghost_age = np.concatenate([age[alive], np.zeros(born, dtype=int)])
        self._ghost_life = np.concatenate([self._ghost_life[alive], life.astype(int)])
