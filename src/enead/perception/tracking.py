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
        fresh = self._tracks is None or self.settings.coast_s <= 0.0
        previous = self._tracks if not fresh else _EMPTY
        tracks_xy, tracks_velocity, tracks_yaw, coasted, out_xy, out_velocity, out_yaw = (
            _update_tracks(
                np.ascontiguousarray(detections.translation[:, :2], dtype=np.float64),
                np.ascontiguousarray(detections.velocity, dtype=np.float64),
                np.ascontiguousarray(detections.yaw, dtype=np.float64),
                np.ascontiguousarray(detections.class_id, dtype=np.int64),
                np.ascontiguousarray(previous.translation[:, :2], dtype=np.float64),
                np.ascontiguousarray(previous.velocity, dtype=np.float64),
                np.ascontiguousarray(previous.yaw, dtype=np.float64),
                np.ascontiguousarray(previous.class_id, dtype=np.int64),
                self._seen_s if not fresh else np.zeros(0),
                time_s - (self._time_s if not fresh else time_s),
                time_s,
                np.asarray(ego_xy, dtype=np.float64),
                float(ego_heading_rad),
                self.settings.gate_m,
                self.settings.coast_s,
            )
        )
        fields = {
            name: np.concatenate([getattr(detections, name), getattr(previous, name)[coasted]])
            for name in ("size_wlh", "class_id", "attribute", "score")
        }
        z = np.concatenate([detections.translation[:, 2], previous.translation[coasted, 2]])
        frame = np.zeros(len(z), dtype=int)
        self._tracks = Boxes.trusted(
            frame=frame,
            translation=np.column_stack([tracks_xy, z]),
            velocity=tracks_velocity,
            yaw=tracks_yaw,
            **fields,
        )
        self._seen_s = np.concatenate([np.full(len(detections), time_s), self._seen_s[coasted]])
        self._time_s = time_s
        return Boxes.trusted(
            frame=frame,
            translation=np.column_stack([out_xy, z]),
            velocity=out_velocity,
            yaw=out_yaw,
            **fields,
        )


_EMPTY = Boxes.trusted(
    frame=np.zeros(0, dtype=int),
    translation=np.zeros((0, 3)),
    size_wlh=np.zeros((0, 3)),
    yaw=np.zeros(0),
    velocity=np.zeros((0, 2)),
    class_id=np.zeros(0, dtype=int),
    attribute=np.zeros(0, dtype=int),
    score=np.zeros(0),
)


@numba.njit(cache=True)
def _update_tracks(
    xy,
    velocity,
    yaw,
    class_id,
    previous_xy,
    previous_velocity,
    previous_yaw,
    previous_class,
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

    Returns the tracks' global xy, velocity and yaw (detections first, then the coasted
    tracks), the indices of the coasted previous tracks, and the tracks in the ego frame.
    """
    m, p = len(yaw), len(previous_yaw)
    to_global_cos, to_global_sin = math.cos(-heading), math.sin(-heading)
    n = m + p  # at most
    tracks_xy, tracks_velocity, tracks_yaw = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    for i in range(m):
        x, y, vx, vy = xy[i, 0], xy[i, 1], velocity[i, 0], velocity[i, 1]
        tracks_xy[i, 0] = ego_xy[0] + (to_global_cos * x + to_global_sin * y)
        tracks_xy[i, 1] = ego_xy[1] + (-to_global_sin * x + to_global_cos * y)
        tracks_velocity[i, 0] = to_global_cos * vx + to_global_sin * vy
        tracks_velocity[i, 1] = -to_global_sin * vx + to_global_cos * vy
        tracks_yaw[i] = yaw[i] + heading
    # link: mutual nearest neighbours of the same class within the gate
    predicted = previous_xy + previous_velocity * dt_s
    distance = np.full((1, p, m), np.inf)
    for a in range(p):
        for b in range(m):
            d = math.hypot(predicted[a, 0] - tracks_xy[b, 0], predicted[a, 1] - tracks_xy[b, 1])
            if previous_class[a] == class_id[b] and d < gate_m:
                distance[0, a, b] = d
    coasting = np.ones(p, dtype=np.bool_)
    coasting[_mutual_nearest(distance)[1]] = False
    coasted = np.flatnonzero(coasting & (time_s - seen_s <= coast_s + 1e-9))
    for k in range(len(coasted)):
        a = coasted[k]
        tracks_xy[m + k] = predicted[a]
        tracks_velocity[m + k] = previous_velocity[a]
        tracks_yaw[m + k] = previous_yaw[a]
    n = m + len(coasted)
    tracks_xy, tracks_velocity, tracks_yaw = tracks_xy[:n], tracks_velocity[:n], tracks_yaw[:n]
    # the policy's view: every track in the ego frame
    cos, sin = math.cos(heading), math.sin(heading)
    out_xy, out_velocity, out_yaw = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    for i in range(n):
        x, y = tracks_xy[i, 0] - ego_xy[0], tracks_xy[i, 1] - ego_xy[1]
        vx, vy = tracks_velocity[i, 0], tracks_velocity[i, 1]
        out_xy[i, 0], out_xy[i, 1] = cos * x + sin * y, -sin * x + cos * y
        out_velocity[i, 0], out_velocity[i, 1] = cos * vx + sin * vy, -sin * vx + cos * vy
        out_yaw[i] = (tracks_yaw[i] - heading + math.pi) % (2.0 * math.pi) - math.pi
    return tracks_xy, tracks_velocity, tracks_yaw, coasted, out_xy, out_velocity, out_yaw
