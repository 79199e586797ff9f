"""Object permanence for the perceived state: detections linked into tracks frame by frame.

A detector reports each frame on its own; its misses come in runs (the emulators' misses
follow an AR(1) process along a track, as real detectors' do), so a vehicle a planner must
respect can vanish from a one-frame state for several decisions. Driving stacks therefore
put a tracker between detection and planning; :class:`ObjectTracker` is a small one:

- each frame, the live tracks are moved at their own velocity to the frame's time (in the
  global frame, so the ego's motion drops out) and linked to the frame's detections by
  mutual nearest neighbours of the same class within ``gate_m``;
- a linked track takes the detection's state; a detection without a track starts one;
- a track without a detection *coasts* (kept at its constant-velocity prediction) until
  ``coast_s`` have passed since it was last detected, then it is dropped.

Its output is every live track in the frame's ego frame: what the policy sees. ``coast_s =
0`` turns tracking off (the frame's detections as they are). The tracker only rearranges
what perception reported; it adds no detection of its own, and its arithmetic (a few
hundred operations per frame) is left out of Ene-P.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from enead.config.schemas import spec
from enead.perception.nds import Boxes
from enead.world.geometry import to_axes


@dataclass
class TrackingSettings:
    coast_s: float = spec(
        1.0,
        help="a track the detector stops reporting is kept, moved at its velocity, this long; "
        "0 = no tracking (each frame's detections as they are)",
        unit="s",
        min=0.0,
        max=10.0,
    )
    gate_m: float = spec(
        3.0, help="a detection continues a track within this distance", unit="m", exclusive_min=0
    )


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
    (batch, previous, next) indices of the pairs where each is the other's nearest, in
    (batch, previous) order.
    """
    return _mutual_nearest(np.asarray(distance, dtype=np.float64))


@numba.njit(cache=True)
def _mutual_nearest(distance):
    batches, previous, following = distance.shape
    pairs = np.zeros((3, batches * min(previous, following)), dtype=np.int64)
    found = 0
    if previous == 0 or following == 0:
        return pairs[0, :0], pairs[1, :0], pairs[2, :0]
    for b in range(batches):
        best_prev = np.empty(following, dtype=np.int64)  # for each next (first of ties)
        for n in range(following):
            best_prev[n] = np.argmin(distance[b, :, n])
        for p in range(previous):
            n = np.argmin(distance[b, p])
            if np.isfinite(distance[b, p, n]) and best_prev[n] == p:
                pairs[0, found], pairs[1, found], pairs[2, found] = b, p, n
                found += 1
    return pairs[0, :found], pairs[1, :found], pairs[2, :found]


class ObjectTracker:
    """Tracks with coasting over per-frame detections; see the module docstring.

    The tracks are kept as arrays in global axes (one row each: centre, velocity, yaw, the
    detection's size, class, attribute and score, and when it was last detected), and one
    compiled call per frame links, coasts and returns them in the ego frame.
    """

    def __init__(self, settings: TrackingSettings) -> None:
        self.settings = settings
        self._tracks: tuple[NDArray, ...] | None = None  # _TRACK_FIELDS, then seen_s
        self._time_s: float | None = None

    def __len__(self) -> int:
        return 0 if self._tracks is None else len(self._tracks[-1])

    def update(
        self, detections: Boxes, time_s: float, ego_xy: NDArray, ego_heading_rad: float
    ) -> Boxes:
        """The live tracks (frame index 0, ego frame) after this frame's detections."""
        fresh = self._tracks is None or self.settings.coast_s <= 0.0
        previous = _NO_TRACKS if fresh else self._tracks
        tracks, out_translation, out_velocity, out_yaw = _update_tracks(
            *(
                np.ascontiguousarray(getattr(detections, name), dtype=dtype)
                for name, dtype in _TRACK_FIELDS
            ),
            *previous,
            time_s - (time_s if fresh else self._time_s),
            time_s,
            np.asarray(ego_xy, dtype=np.float64),
            float(ego_heading_rad),
            self.settings.gate_m,
            self.settings.coast_s,
        )
        self._tracks, self._time_s = tracks, time_s
        _, _, _, size_wlh, class_id, attribute, score, _ = tracks
        return Boxes.trusted(
            frame=np.zeros(len(out_yaw), dtype=int),
            translation=out_translation,
            velocity=out_velocity,
            yaw=out_yaw,
            size_wlh=size_wlh,
            class_id=class_id,
            attribute=attribute,
            score=score,
        )


# a track's fields as the tracker keeps them (global axes), then when it was last detected
_TRACK_FIELDS = (
    ("translation", np.float64),
    ("velocity", np.float64),
    ("yaw", np.float64),
    ("size_wlh", np.float64),
    ("class_id", np.int64),
    ("attribute", np.int64),
    ("score", np.float64),
)
_NO_TRACKS = (
    np.zeros((0, 3)),
    np.zeros((0, 2)),
    np.zeros(0),
    np.zeros((0, 3)),
    np.zeros(0, dtype=np.int64),
    np.zeros(0, dtype=np.int64),
    np.zeros(0),
    np.zeros(0),
)


@numba.njit(cache=True)
def _update_tracks(
    translation,
    velocity,
    yaw,
    size_wlh,
    class_id,
    attribute,
    score,
    previous_translation,
    previous_velocity,
    previous_yaw,
    previous_size,
    previous_class,
    previous_attribute,
    previous_score,
    seen_s,
    dt_s,
    time_s,
    ego_xy,
    heading,
    gate_m,
    coast_s,
):
    """One frame of the tracker in global axes: the detections become tracks, the previous
    tracks they do not continue coast (moved at their velocity) while young enough.

    Returns the tracks (the fields of _TRACK_FIELDS and seen_s; detections first, then the
    coasted tracks) and their translation, velocity and yaw in the ego frame.
    """
    m, p = len(yaw), len(previous_yaw)
    to_global_cos, to_global_sin = math.cos(-heading), math.sin(-heading)
    n = m + p  # at most
    tracks_xyz, tracks_velocity, tracks_yaw = np.empty((n, 3)), np.empty((n, 2)), np.empty(n)
    for i in range(m):
        x, y, vx, vy = translation[i, 0], translation[i, 1], velocity[i, 0], velocity[i, 1]
        tracks_xyz[i, 0] = ego_xy[0] + (to_global_cos * x + to_global_sin * y)
        tracks_xyz[i, 1] = ego_xy[1] + (-to_global_sin * x + to_global_cos * y)
        tracks_xyz[i, 2] = translation[i, 2]
        tracks_velocity[i, 0] = to_global_cos * vx + to_global_sin * vy
        tracks_velocity[i, 1] = -to_global_sin * vx + to_global_cos * vy
        tracks_yaw[i] = yaw[i] + heading
    # link: mutual nearest neighbours of the same class within the gate
    predicted = previous_translation[:, :2] + previous_velocity * dt_s
    distance = np.full((1, p, m), np.inf)
    for a in range(p):
        for b in range(m):
            d = math.hypot(predicted[a, 0] - tracks_xyz[b, 0], predicted[a, 1] - tracks_xyz[b, 1])
            if previous_class[a] == class_id[b] and d < gate_m:
                distance[0, a, b] = d
    coasting = np.ones(p, dtype=np.bool_)
    coasting[_mutual_nearest(distance)[1]] = False
    coasted = np.flatnonzero(coasting & (time_s - seen_s <= coast_s + 1e-9))
    n = m + len(coasted)
    size, classes, attributes = np.empty((n, 3)), np.empty(n, np.int64), np.empty(n, np.int64)
    scores, seen = np.empty(n), np.empty(n)
    size[:m], classes[:m], attributes[:m], scores[:m] = size_wlh, class_id, attribute, score
    seen[:m] = time_s
    for k in range(len(coasted)):
        a, row = coasted[k], m + k
        tracks_xyz[row, 0], tracks_xyz[row, 1] = predicted[a, 0], predicted[a, 1]
        tracks_xyz[row, 2] = previous_translation[a, 2]
        tracks_velocity[row] = previous_velocity[a]
        tracks_yaw[row] = previous_yaw[a]
        size[row], classes[row], attributes[row] = (
            previous_size[a],
            previous_class[a],
            previous_attribute[a],
        )
        scores[row], seen[row] = previous_score[a], seen_s[a]
    tracks_xyz, tracks_velocity, tracks_yaw = tracks_xyz[:n], tracks_velocity[:n], tracks_yaw[:n]
    tracks = (tracks_xyz, tracks_velocity, tracks_yaw, size, classes, attributes, scores, seen)
    return (tracks, *_in_ego_frame(tracks_xyz, tracks_velocity, tracks_yaw, ego_xy, heading))


@numba.njit(cache=True)
def _in_ego_frame(xyz, velocity, yaw, ego_xy, heading):
    """The policy's view: tracks (global axes) in the ego frame of pose (ego_xy, heading)."""
    n = len(yaw)
    cos, sin = math.cos(heading), math.sin(heading)
    out_xyz, out_velocity, out_yaw = np.empty((n, 3)), np.empty((n, 2)), np.empty(n)
    for i in range(n):
        x, y = xyz[i, 0] - ego_xy[0], xyz[i, 1] - ego_xy[1]
        vx, vy = velocity[i, 0], velocity[i, 1]
        out_xyz[i, 0], out_xyz[i, 1] = cos * x + sin * y, -sin * x + cos * y
        out_xyz[i, 2] = xyz[i, 2]
        out_velocity[i, 0], out_velocity[i, 1] = cos * vx + sin * vy, -sin * vx + cos * vy
        out_yaw[i] = (yaw[i] - heading + math.pi) % (2.0 * math.pi) - math.pi
    return out_xyz, out_velocity, out_yaw
