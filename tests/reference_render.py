"""The surround renderer as it was before its per-frame and per-camera work was shared
(commit bf5d698): each camera tile computed its background from its rays and every box's
corners, faces and colour on its own. Bodies unchanged; the tests' reference for
enead.classifier.render (the images must stay the same bit for bit: the classifier was
trained on them). Not a code path of EneAD.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from enead.classifier.render import (
    ASPHALT,
    CAMERA_HEIGHT_M,
    CAMERAS,
    DASH_LENGTH_M,
    DASH_PERIOD_M,
    FACES,
    GRASS,
    MARKING,
    MARKING_WIDTH_M,
    NEAR_M,
    SKY_HORIZON,
    SKY_TOP,
    RoadGeometry,
    SurroundRenderer,
    _colour,
    _corners,
    _rays,
    _rotation,
)
from enead.world.clip import Clip


def render(renderer: SurroundRenderer, clip: Clip, frame: int) -> NDArray:
    """``renderer.render(clip, frame)`` as the code of bf5d698 computed it."""
    height, width = renderer.tile_hw
    tiles = []
    for _, yaw, fov in CAMERAS:
        rotation = _rotation(yaw)
        rays = _rays(fov, width, height) @ rotation.T  # in the ego frame
        focal = (width / 2.0) / np.tan(np.radians(fov) / 2.0)
        tiles.append(_tile(renderer, clip, frame, rays, rotation, focal))
    mosaic = np.vstack([np.hstack(tiles[:3]), np.hstack(tiles[3:])])
    return np.clip(np.rint(mosaic), 0, 255).astype(np.uint8)


def _background(
    rays_ego: NDArray, road: RoadGeometry, lane: int, offset_m: float, position_m: float
) -> NDArray:
    """Sky, road with markings and grass for every pixel (float RGB)."""
    h, w, _ = rays_ego.shape
    image = np.empty((h, w, 3))
    dz = rays_ego[..., 2]
    elevation = np.clip(dz / np.hypot(rays_ego[..., 0], rays_ego[..., 1]), 0.0, 1.0)[..., None]
    image[:] = SKY_HORIZON + (SKY_TOP - SKY_HORIZON) * np.sqrt(elevation)
    ground = dz < -1e-6
    t = np.where(ground, CAMERA_HEIGHT_M / np.maximum(-dz, 1e-6), 0.0)
    x = rays_ego[..., 0] * t
    y = rays_ego[..., 1] * t
    # Lateral position from the road's right edge (the ego is in lane `lane`, 0 = rightmost).
    from_right = y + (lane + 0.5) * road.lane_width_m + offset_m
    on_road = ground & (from_right >= 0.0) & (from_right <= road.lanes * road.lane_width_m)
    image[ground & ~on_road] = GRASS
    image[on_road] = ASPHALT
    line_index = np.rint(from_right / road.lane_width_m)
    near_line = np.abs(from_right - line_index * road.lane_width_m) < MARKING_WIDTH_M
    edge = (line_index == 0) | (line_index == road.lanes)
    dashed = np.mod(x + position_m, DASH_PERIOD_M) < DASH_LENGTH_M
    marking = on_road & near_line & (edge | dashed)
    # Fade distant markings into the asphalt: a pixel there covers more than a line's width.
    fade = np.clip(1.0 - (t - 25.0) / 60.0, 0.0, 1.0)[..., None]
    image[marking] = (ASPHALT + (MARKING - ASPHALT) * fade)[marking]
    return image


def _tile(
    renderer, clip: Clip, frame: int, rays: NDArray, rotation: NDArray, focal: float
) -> NDArray:
    image = _background(
        rays,
        renderer.road,
        int(clip.ego_lane[frame]),
        float(clip.ego_lateral_offset_m[frame]),
        float(clip.ego_road_position_m[frame]),
    )
    rows = clip.frame_slice(frame)
    centers = clip.box_center[rows]
    order = np.argsort(-np.linalg.norm(centers[:, :2], axis=1))  # painter's: far first
    scale = 16  # cv2 draws with 4 fractional bits: sub-pixel polygon edges
    for index in order:
        corners = _corners(
            centers[index], clip.box_size_wlh[rows][index], clip.box_yaw_rad[rows][index]
        )
        uv, depth = renderer._project(corners, rotation, focal)
        if np.any(depth < NEAR_M):
            continue  # partly behind this camera: a neighbouring camera shows it
        colour = _colour(int(clip.box_class[rows][index]), int(clip.box_track[rows][index]))
        eye = np.array([0.0, 0.0, CAMERA_HEIGHT_M])
        box_center = corners.mean(axis=0)
        for face, shade in FACES:
            face_points = corners[list(face)]
            normal = face_points.mean(axis=0) - box_center
            if np.dot(normal, face_points.mean(axis=0) - eye) >= 0.0:
                continue  # faces away from the camera
            polygon = np.rint(uv[list(face)] * scale).astype(np.int32)
            cv2.fillConvexPoly(image, polygon, (colour * shade).tolist(), cv2.LINE_AA, 4)
    return image
