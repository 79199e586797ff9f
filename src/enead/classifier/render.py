"""Surround-camera images of a SUMO scene: what the ego's six cameras would see.

The paper stitches nuScenes' six surround cameras into one image instance. Here each camera is
a pinhole ray-caster over the scene of one clip frame: sky, the motorway (asphalt, solid edge
lines, dashed lane lines that move with the ego), grass beyond it, and every ground-truth
vehicle as a shaded cuboid in a colour of its class, drawn far to near. The six views are tiled
2 x 3 like nuScenes' stitching (front-left, front, front-right over back-left, back,
back-right). Rendering is clean: weather and light are applied afterwards by
enead.classifier.corruption, at the scenario's condition and severity.

Only vehicles within the world's sensor range exist in a clip (50 m), and the road is drawn
straight (its 2000 m radius bends it by 0.6 m at 50 m).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from enead.world.clip import Clip

# nuScenes' camera rig: yaw (deg, left positive) and horizontal field of view (deg).
CAMERAS = (
    ("front_left", 55.0, 70.0),
    ("front", 0.0, 70.0),
    ("front_right", -55.0, 70.0),
    ("back_left", 110.0, 70.0),
    ("back", 180.0, 110.0),
    ("back_right", -110.0, 70.0),
)
CAMERA_HEIGHT_M = 1.5
NEAR_M = 0.3

SKY_TOP, SKY_HORIZON = np.array([110, 160, 225.0]), np.array([200, 220, 240.0])  # RGB
ASPHALT, GRASS, MARKING = np.array([85, 85, 90.0]), np.array([70, 120, 55.0]), np.array([235.0] * 3)
MARKING_WIDTH_M, DASH_PERIOD_M, DASH_LENGTH_M = 0.15, 12.0, 3.0  # German motorway dashes
CLASS_COLOURS = {  # truck and bus: fixed liveries; cars: a paint colour per vehicle
    1: np.array([230, 230, 225.0]),
    2: np.array([220, 170, 30.0]),
}
CAR_PAINTS = np.array(
    [[200, 30, 30], [30, 60, 160], [20, 20, 20], [190, 190, 195], [240, 240, 240], [40, 110, 60]],
    dtype=float,
)
# Face shading (Lambert-like, light from above-front): top, sides, front/back.
SHADE_TOP, SHADE_SIDE, SHADE_END = 1.0, 0.7, 0.82
_EYE = np.array([0.0, 0.0, CAMERA_HEIGHT_M])  # the cameras' centre, ego frame


@dataclass(frozen=True)
class RoadGeometry:
    lanes: int
    lane_width_m: float


def _rays(fov_deg: float, width: int, height: int) -> NDArray:
    """Unit-focal ray directions (x forward, y left, z up) of a camera looking along +x."""
    focal = (width / 2.0) / np.tan(np.radians(fov_deg) / 2.0)
    u = (np.arange(width) + 0.5 - width / 2.0) / focal
    v = (np.arange(height) + 0.5 - height / 2.0) / focal
    uu, vv = np.meshgrid(u, v)
    return np.stack([np.ones_like(uu), -uu, -vv], axis=-1)  # (H, W, 3)


def _rotation(yaw_deg: float) -> NDArray:
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class _CameraBackground:
    """What a camera's background takes from its rays alone, computed once: the sky, which
    pixels see the ground, where (x, y) and how far (t), and the markings' faded colour."""

    sky: NDArray  # (H, W, 3) float RGB of every pixel as sky
    ground: NDArray  # (H, W) bool
    x: NDArray  # (H, W) ground point, ego frame
    y: NDArray
    marking_colour: NDArray  # (H, W, 3)

    @classmethod
    def of(cls, rays_ego: NDArray) -> _CameraBackground:
        h, w, _ = rays_ego.shape
        sky = np.empty((h, w, 3))
        dz = rays_ego[..., 2]
        elevation = np.clip(dz / np.hypot(rays_ego[..., 0], rays_ego[..., 1]), 0.0, 1.0)[..., None]
        sky[:] = SKY_HORIZON + (SKY_TOP - SKY_HORIZON) * np.sqrt(elevation)
        ground = dz < -1e-6
        t = np.where(ground, CAMERA_HEIGHT_M / np.maximum(-dz, 1e-6), 0.0)
        # Fade distant markings into the asphalt: a pixel there covers more than a line's width.
        fade = np.clip(1.0 - (t - 25.0) / 60.0, 0.0, 1.0)[..., None]
        colour = ASPHALT + (MARKING - ASPHALT) * fade
        return cls(sky, ground, rays_ego[..., 0] * t, rays_ego[..., 1] * t, colour)


def _background(
    camera: _CameraBackground, road: RoadGeometry, lane: int, offset_m: float, position_m: float
) -> NDArray:
    """Sky, road with markings and grass for every pixel (float RGB)."""
    image = camera.sky.copy()
    ground, x, y = camera.ground, camera.x, camera.y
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
    image[marking] = camera.marking_colour[marking]
    return image


def _corners(center: NDArray, size_wlh: NDArray, yaw: float) -> NDArray:
    """The 8 corners of a box in the ego frame: bottom 4 then top 4, counter-clockwise."""
    w, length, h = size_wlh
    xs = np.array([1, 1, -1, -1]) * length / 2.0
    ys = np.array([1, -1, -1, 1]) * w / 2.0
    c, s = np.cos(yaw), np.sin(yaw)
    footprint = np.stack([c * xs - s * ys, s * xs + c * ys], axis=1) + center[:2]
    bottom = np.column_stack([footprint, np.full(4, center[2] - h / 2.0)])
    top = np.column_stack([footprint, np.full(4, center[2] + h / 2.0)])
    return np.vstack([bottom, top])


# Faces as corner indices (bottom 0-3, top 4-7) with their shade.
FACES = (
    ((4, 5, 6, 7), SHADE_TOP),
    ((0, 1, 5, 4), SHADE_END),  # front
    ((2, 3, 7, 6), SHADE_END),  # back
    ((1, 2, 6, 5), SHADE_SIDE),  # right
    ((3, 0, 4, 7), SHADE_SIDE),  # left
)


def _colour(class_id: int, track: int) -> NDArray:
    if class_id in CLASS_COLOURS:
        return CLASS_COLOURS[class_id]
    return CAR_PAINTS[zlib.crc32(str(track).encode()) % len(CAR_PAINTS)]


class SurroundRenderer:
    """Renders clip frames as a 2 x 3 mosaic of ``tile_hw`` camera images (uint8 RGB)."""

    def __init__(self, road: RoadGeometry, tile_hw: tuple[int, int]) -> None:
        height, width = tile_hw
        if height < 8 or width < 8:
            raise ValueError(f"tile size {tile_hw}: each camera image needs at least 8 x 8 pixels")
        self.road, self.tile_hw = road, (int(height), int(width))
        self.cameras = []
        for name, yaw, fov in CAMERAS:
            rotation = _rotation(yaw)
            rays = _rays(fov, width, height) @ rotation.T  # in the ego frame
            focal = (width / 2.0) / np.tan(np.radians(fov) / 2.0)
            self.cameras.append((name, rotation, _CameraBackground.of(rays), focal))

    @property
    def image_hw(self) -> tuple[int, int]:
        return 2 * self.tile_hw[0], 3 * self.tile_hw[1]

    def _project(self, points_ego: NDArray, rotation: NDArray, focal: float) -> NDArray:
        cam = (points_ego - np.array([0.0, 0.0, CAMERA_HEIGHT_M])) @ rotation  # to camera axes
        height, width = self.tile_hw
        u = width / 2.0 - focal * cam[:, 1] / cam[:, 0]
        v = height / 2.0 - focal * cam[:, 2] / cam[:, 0]
        return np.column_stack([u, v]), cam[:, 0]

    def _vehicles(self, clip: Clip, frame: int) -> list[tuple]:
        """The frame's vehicles far to near (painter's order), each once for all cameras:
        its corners, colour, and each face's corners, shade and outward normal."""
        rows = clip.frame_slice(frame)
        centers = clip.box_center[rows]
        sizes, yaws = clip.box_size_wlh[rows], clip.box_yaw_rad[rows]
        classes, tracks = clip.box_class[rows], clip.box_track[rows]
        vehicles = []
        for index in np.argsort(-np.linalg.norm(centers[:, :2], axis=1)):
            corners = _corners(centers[index], sizes[index], yaws[index])
            box_center = corners.mean(axis=0)
            faces = []
            for face, shade in FACES:
                face_mean = corners[list(face)].mean(axis=0)
                faces.append((list(face), shade, face_mean - box_center, face_mean - _EYE))
            colour = _colour(int(classes[index]), int(tracks[index]))
            vehicles.append((corners, colour, faces))
        return vehicles

    def _tile(self, clip: Clip, frame: int, camera, vehicles: list[tuple]) -> NDArray:
        _, rotation, background, focal = camera
        image = _background(
            background,
            self.road,
            int(clip.ego_lane[frame]),
            float(clip.ego_lateral_offset_m[frame]),
            float(clip.ego_road_position_m[frame]),
        )
        scale = 16  # cv2 draws with 4 fractional bits: sub-pixel polygon edges
        for corners, colour, faces in vehicles:
            uv, depth = self._project(corners, rotation, focal)
            if np.any(depth < NEAR_M):
                continue  # partly behind this camera: a neighbouring camera shows it
            for face, shade, normal, to_face in faces:
                if np.dot(normal, to_face) >= 0.0:
                    continue  # faces away from the camera
                polygon = np.rint(uv[face] * scale).astype(np.int32)
                cv2.fillConvexPoly(image, polygon, (colour * shade).tolist(), cv2.LINE_AA, 4)
        return image

    def render(self, clip: Clip, frame: int) -> NDArray:
        if not 0 <= frame < clip.frames:
            raise IndexError(f"frame {frame} is outside the clip's {clip.frames} frames")
        vehicles = self._vehicles(clip, frame)
        tiles = [self._tile(clip, frame, camera, vehicles) for camera in self.cameras]
        mosaic = np.vstack([np.hstack(tiles[:3]), np.hstack(tiles[3:])])
        return np.clip(np.rint(mosaic), 0, 255).astype(np.uint8)
