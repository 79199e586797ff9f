"""Ground-truth boxes in the ego frame, and how much of each box other vehicles hide.

Ego frame: origin on the ground under the centre of the ego, x forward, y left, z up (the
nuScenes ego-frame convention). Yaw is relative to the ego's heading, in (-pi, pi].

Occlusion is measured from the sensor origin (``height_m`` above the ego's centre) in 2.5-D:
``rays`` bearings sweep each box's angular extent; along a bearing, a nearer box hides the
lower part of the farther one up to the height where the sight line over the nearer box's
roof passes at the farther box's distance. A box's occlusion is the hidden share of its
silhouette (0 = fully visible, 1 = fully hidden).

The per-box transform and the occlusion sweep run every frame of the closed loop on a few
boxes, where numpy's per-call overhead is most of the cost; they are compiled loops (numba),
checked against the numpy formulation they replaced (tests/reference_numpy.py) to 1e-9.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray


def wrap_angle(angle: NDArray) -> NDArray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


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
    n = len(heading)
    return _to_ego_frame(
        np.broadcast_to(np.asarray(ego_xy, dtype=np.float64), (n, 2)),
        np.broadcast_to(np.asarray(ego_heading, dtype=np.float64), (n,)),
        np.asarray(front_xy, dtype=np.float64).reshape(n, 2),
        np.asarray(heading, dtype=np.float64),
        np.asarray(length, dtype=np.float64),
        np.asarray(speed, dtype=np.float64),
        np.asarray(lateral_speed, dtype=np.float64),
    )


@numba.njit(cache=True)
def _to_ego_frame(ego_xy, ego_heading, front_xy, heading, length, speed, lateral_speed):
    n = len(heading)
    centre, yaw, velocity = np.empty((n, 2)), np.empty(n), np.empty((n, 2))
    for i in range(n):
        cos, sin = math.cos(heading[i]), math.sin(heading[i])
        half = 0.5 * length[i]
        dx = front_xy[i, 0] - half * cos - ego_xy[i, 0]
        dy = front_xy[i, 1] - half * sin - ego_xy[i, 1]
        vx = speed[i] * cos + lateral_speed[i] * -sin
        vy = speed[i] * sin + lateral_speed[i] * cos
        ego_cos, ego_sin = math.cos(ego_heading[i]), math.sin(ego_heading[i])
        centre[i, 0], centre[i, 1] = ego_cos * dx + ego_sin * dy, -ego_sin * dx + ego_cos * dy
        velocity[i, 0], velocity[i, 1] = ego_cos * vx + ego_sin * vy, -ego_sin * vx + ego_cos * vy
        yaw[i] = _wrap(heading[i] - ego_heading[i])
    return centre, yaw, velocity


@numba.njit(cache=True, inline="always")
def _wrap(angle):
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def to_axes(v: NDArray, heading: NDArray | float) -> NDArray:
    """Vectors (n, 2) expressed in axes turned by ``heading`` (scalar or (n,)): global axes
    into an ego's with the ego's heading, an ego's back into global ones with minus it."""
    cos, sin = np.cos(heading), np.sin(heading)
    return np.stack([cos * v[:, 0] + sin * v[:, 1], -sin * v[:, 0] + cos * v[:, 1]], axis=-1)


def box_corners(centre: NDArray, yaw: NDArray, length: NDArray, width: NDArray) -> NDArray:
    """(..., 4, 2) footprint corners of boxes (centre (..., 2), yaw, length, width (...,))."""
    signs = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, -1.0], [-1.0, 1.0]])
    local = signs * np.stack([length, width], axis=-1)[..., None, :] / 2.0
    cos, sin = np.cos(yaw)[..., None], np.sin(yaw)[..., None]
    x = local[..., 0] * cos - local[..., 1] * sin
    y = local[..., 0] * sin + local[..., 1] * cos
    return centre[..., None, :] + np.stack([x, y], axis=-1)


CORNER_SIGNS = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, -1.0], [-1.0, 1.0]])


def occlusion(
    frame_box_start: NDArray,
    centre: NDArray,
    yaw: NDArray,
    size_lwh: NDArray,
    sensor_height_m: float,
    rays: int = 24,
) -> NDArray:
    """Hidden share of each box; boxes of frame f are rows ``frame_box_start[f]`` to
    ``frame_box_start[f + 1]`` (the clip layout), and only boxes of one frame hide each other.

    centre (B, 2), yaw (B,), size_lwh (B, 3) as (length, width, height); returns (B,).
    """
    return _occlusion(
        np.asarray(frame_box_start, dtype=np.int64),
        np.asarray(centre, dtype=np.float64).reshape(-1, 2),
        np.asarray(yaw, dtype=np.float64),
        np.asarray(size_lwh, dtype=np.float64).reshape(-1, 3),
        float(sensor_height_m),
        int(rays),
    )


@numba.njit(cache=True)
def _occlusion(frame_box_start, centre, yaw, size_lwh, sensor_height_m, rays):
    share = np.zeros(len(yaw))
    for f in range(len(frame_box_start) - 1):
        first, stop = frame_box_start[f], frame_box_start[f + 1]
        if stop > first:
            share[first:stop] = _occlusion_one_frame(
                centre[first:stop], yaw[first:stop], size_lwh[first:stop], sensor_height_m, rays
            )
    return share


@numba.njit(cache=True)
def _occlusion_one_frame(centre, yaw, size_lwh, sensor_height_m, rays):
    """The 2.5-D ray sweep of the module docstring over one frame's boxes."""
    n = len(yaw)
    corner_bearing = np.empty((n, 4))
    near, bearing, distance = np.empty(n), np.empty(n), np.empty(n)
    for b in range(n):
        cos, sin = math.cos(yaw[b]), math.sin(yaw[b])
        bearing[b] = math.atan2(centre[b, 1], centre[b, 0])
        distance[b] = math.sqrt(centre[b, 0] * centre[b, 0] + centre[b, 1] * centre[b, 1])
        near[b] = np.inf
        for k in range(4):
            lx = CORNER_SIGNS[k, 0] * size_lwh[b, 0] / 2.0
            ly = CORNER_SIGNS[k, 1] * size_lwh[b, 1] / 2.0
            x = centre[b, 0] + (lx * cos - ly * sin)
            y = centre[b, 1] + (lx * sin + ly * cos)
            corner_bearing[b, k] = math.atan2(y, x)
            near[b] = min(near[b], math.sqrt(x * x + y * y))
    share = np.zeros(n)
    for t in range(n):
        # the target's rays, as bearings relative to its own centre bearing
        low, high = _extent(corner_bearing[t], bearing[t])
        total = 0.0
        for ray in range(rays):
            offset = low + (high - low) * ((ray + 0.5) / rays)
            worst = 0.0  # the worst occluder of this ray
            for o in range(n):
                if o == t or not distance[o] < distance[t]:
                    continue
                o_low, o_high = _extent(corner_bearing[o], bearing[t])
                if o_high - o_low > math.pi or offset < o_low or offset > o_high:
                    continue  # wraps around (not in front of the target), or misses the ray
                # the sight line over the occluder's roof, at the target's distance
                shadow = sensor_height_m + (size_lwh[o, 2] - sensor_height_m) * (
                    distance[t] / max(near[o], 1e-3)
                )
                worst = max(worst, min(max(shadow / max(size_lwh[t, 2], 1e-3), 0.0), 1.0))
            total += worst
        share[t] = total / rays
    return share


@numba.njit(cache=True, inline="always")
def _extent(corner_bearing, bearing):
    """(lowest, highest) corner bearing relative to ``bearing``."""
    low, high = np.inf, -np.inf
    for k in range(4):
        relative = _wrap(corner_bearing[k] - bearing)
        low, high = min(low, relative), max(high, relative)
    return low, high


def first_contact(
    ego_xy: NDArray,
    ego_heading: float,
    ego_length_m: float,
    ego_width_m: float,
    centre: NDArray,
    heading: NDArray,
    length: NDArray,
    width: NDArray,
) -> int:
    """The index of the first of n footprints (centre (n, 2), heading, length, width) that
    touches the ego's, -1 if none: rectangles, by the separating-axis test (they touch unless
    an edge direction of one of them separates their projections; touching edges count)."""
    return int(
        _first_contact(
            np.asarray(ego_xy, dtype=np.float64),
            float(ego_heading),
            float(ego_length_m),
            float(ego_width_m),
            np.asarray(centre, dtype=np.float64).reshape(-1, 2),
            np.asarray(heading, dtype=np.float64),
            np.asarray(length, dtype=np.float64),
            np.asarray(width, dtype=np.float64),
        )
    )


@numba.njit(cache=True)
def _first_contact(ego_xy, ego_heading, ego_length, ego_width, centre, heading, length, width):
    ego_radius = 0.5 * math.hypot(ego_length, ego_width)
    for i in range(len(heading)):
        dx, dy = centre[i, 0] - ego_xy[0], centre[i, 1] - ego_xy[1]
        reach = ego_radius + 0.5 * math.hypot(length[i], width[i])
        if dx * dx + dy * dy > reach * reach:
            continue  # beyond each other's bounding circles
        separated = False
        for axis_heading in (ego_heading, heading[i]):
            for turn in (0.0, 0.5 * math.pi):
                ax, ay = math.cos(axis_heading + turn), math.sin(axis_heading + turn)
                gap = abs(dx * ax + dy * ay)
                ego_half = _half_extent(ego_heading, ego_length, ego_width, ax, ay)
                other_half = _half_extent(heading[i], length[i], width[i], ax, ay)
                if gap > ego_half + other_half:
                    separated = True
        if not separated:
            return i
    return -1


@numba.njit(cache=True, inline="always")
def _half_extent(yaw, length, width, ax, ay):
    """Half the extent of a length x width rectangle turned by ``yaw`` along axis (ax, ay)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return 0.5 * length * abs(c * ax + s * ay) + 0.5 * width * abs(-s * ax + c * ay)


@numba.njit(cache=True)
def one_frame_boxes(
    ego_xy,
    ego_heading,
    front_xy,
    heading,
    size_lwh,
    speed,
    lateral_speed,
    range_m,
    rays,
    sensor_height_m,
    with_occlusion,
):
    """The closed loop's snapshot of one frame in one pass: the neighbours within ``range_m``
    as a clip's box arrays (float32, as a recorded clip stores them). Returns (kept rows,
    centre (n, 3), size (w, l, h), yaw, velocity, distance, hidden share); the same numbers
    as the clip's general assembly (to_ego_frame, the range filter, occlusion), which it
    replaces where a frame comes alone (tested equal)."""
    n = len(heading)
    frame_xy = np.empty((n, 2))
    frame_xy[:, 0], frame_xy[:, 1] = ego_xy[0], ego_xy[1]
    centre, yaw, velocity = _to_ego_frame(
        frame_xy,
        np.full(n, ego_heading),
        front_xy,
        heading,
        np.ascontiguousarray(size_lwh[:, 0]),
        speed,
        lateral_speed,
    )
    distance = np.sqrt(centre[:, 0] * centre[:, 0] + centre[:, 1] * centre[:, 1])
    kept = np.flatnonzero(distance <= range_m)
    m = len(kept)
    box_centre, box_size = np.empty((m, 3), np.float32), np.empty((m, 3), np.float32)
    box_yaw, box_velocity = np.empty(m, np.float32), np.empty((m, 2), np.float32)
    box_distance = np.empty(m, np.float32)
    kept_centre, kept_yaw = np.empty((m, 2)), np.empty(m)
    kept_size = np.empty((m, 3))
    for row in range(m):
        i = kept[row]
        kept_centre[row], kept_yaw[row], kept_size[row] = centre[i], yaw[i], size_lwh[i]
        box_centre[row, 0], box_centre[row, 1] = centre[i, 0], centre[i, 1]
        box_centre[row, 2] = size_lwh[i, 2] / 2.0
        box_size[row, 0], box_size[row, 1] = size_lwh[i, 1], size_lwh[i, 0]
        box_size[row, 2] = size_lwh[i, 2]
        box_yaw[row], box_distance[row] = yaw[i], distance[i]
        box_velocity[row, 0], box_velocity[row, 1] = velocity[i, 0], velocity[i, 1]
    hidden = np.zeros(m, np.float32)
    if with_occlusion and m:
        share = _occlusion_one_frame(kept_centre, kept_yaw, kept_size, sensor_height_m, rays)
        for row in range(m):
            hidden[row] = share[row]
    return kept, box_centre, box_size, box_yaw, box_velocity, box_distance, hidden
