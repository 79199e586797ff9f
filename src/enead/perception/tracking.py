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

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from enead.config.schemas import spec
from enead.perception.nds import BOX_FIELDS, Boxes
from enead.world.geometry import to_axes, wrap_angle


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
