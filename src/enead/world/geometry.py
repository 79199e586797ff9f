"""Ground-truth boxes in the ego frame, and how much of each box other vehicles hide.

Ego frame: origin on the ground under the centre of the ego, x forward, y left, z up (the
nuScenes ego-frame convention). Yaw is relative to the ego's heading, in (-pi, pi].

Occlusion is measured from the sensor origin (``height_m`` above the ego's centre) in 2.5-D:
``rays`` bearings sweep each box's angular extent; along a bearing, a nearer box hides the
lower part of the farther one up to the height where the sight line over the nearer box's
roof passes at the farther box's distance. A box's occlusion is the hidden share of its
silhouette (0 = fully visible, 1 = fully hidden).
"""

from __future__ import annotations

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
    direction = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    normal = np.stack([-direction[..., 1], direction[..., 0]], axis=-1)
    centre = front_xy - 0.5 * np.asarray(length)[:, None] * direction
    velocity = np.asarray(speed)[:, None] * direction + np.asarray(lateral_speed)[:, None] * normal
    return (
        to_axes(centre - np.asarray(ego_xy), ego_heading),
        wrap_angle(heading - ego_heading),
        to_axes(velocity, ego_heading),
    )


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
