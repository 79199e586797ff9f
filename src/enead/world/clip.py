"""A recorded scenario clip: per 20 Hz frame, the ego's state and the ground-truth boxes.

On disk (format version 1) a clip is one ``.npz`` (uncompressed, so loading is a memory copy)
with the arrays below; boxes of all frames are concatenated and ``frame_box_start[f]`` to
``frame_box_start[f + 1]`` are frame f's. Units: m, s, rad, m/s, m/s^2. Box conventions follow
nuScenes: size is (w, l, h), the centre is the box's geometric centre (z = h / 2 above the
road), yaw is about z. docs/world.md documents every field.
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from enead.utils.run import atomic_target
from enead.world.config import SensorConfig
from enead.world.geometry import occlusion, one_frame_boxes, to_ego_frame
from enead.world.sim import EgoState, HighwaySimulation, Neighbours

FORMAT_VERSION = 1


class ClipFormatError(ValueError):
    """A clip file that is missing, partial or not of this format; the message names it."""


@dataclass
class Clip:
    time_s: NDArray  # (F,)
    ego_xy: NDArray  # (F, 2) global frame, centre of the footprint
    ego_heading_rad: NDArray  # (F,)
    ego_speed_mps: NDArray  # (F,)
    ego_accel_mps2: NDArray  # (F,)
    ego_lane: NDArray  # (F,) int8, 0 = rightmost
    ego_lateral_offset_m: NDArray  # (F,) from the lane centre, positive = left
    ego_road_position_m: NDArray  # (F,) distance along the road
    frame_box_start: NDArray  # (F + 1,) int64
    box_center: NDArray  # (B, 3) ego frame
    box_size_wlh: NDArray  # (B, 3)
    box_yaw_rad: NDArray  # (B,) relative to the ego's heading
    box_velocity: NDArray  # (B, 2) the vehicle's own velocity in the ego frame's axes
    box_class: NDArray  # (B,) int8 index into enead.world.config.VEHICLE_CLASSES
    box_track: NDArray  # (B,) int64, unique per vehicle within the clip
    box_distance_m: NDArray  # (B,) centre distance from the ego, in the ground plane
    box_occlusion: NDArray  # (B,) hidden share of the box as the sensor sees it, 0..1
    density_measured: NDArray  # (K,) veh/km/lane around the ego, every control period
    ego_battery_wh: NDArray  # (2,) SUMO's consumed and regenerated energy over the clip

    @property
    def frames(self) -> int:
        return int(self.time_s.shape[0])

    @property
    def boxes(self) -> int:
        return int(self.box_class.shape[0])

    def frame_slice(self, frame: int) -> slice:
        return slice(int(self.frame_box_start[frame]), int(self.frame_box_start[frame + 1]))

    def at(self, frame: int) -> Clip:
        """Frame ``frame`` alone, as a one-frame clip (the form closed-loop perception takes)."""
        rows = self.frame_slice(frame)
        per_frame = {"time_s", "ego_xy", "ego_heading_rad", "ego_speed_mps", "ego_accel_mps2"}
        per_frame |= {"ego_lane", "ego_lateral_offset_m", "ego_road_position_m"}
        values = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in per_frame:
                values[f.name] = value[frame : frame + 1]
            elif f.name.startswith("box_"):
                values[f.name] = value[rows]
            else:
                values[f.name] = value
        values["frame_box_start"] = np.array([0, rows.stop - rows.start], dtype=np.int64)
        return Clip(**values)

    def save(self, path: Path) -> None:
        """Write atomically: the file is complete or absent."""
        with atomic_target(path) as tmp, tmp.open("wb") as stream:
            np.savez(
                stream,
                format_version=np.array(FORMAT_VERSION),
                **{f.name: getattr(self, f.name) for f in fields(self)},
            )
            stream.flush()
            os.fsync(stream.fileno())

    @classmethod
    def load(cls, path: Path) -> Clip:
        try:
            with np.load(path, allow_pickle=False) as data:
                version = int(data["format_version"]) if "format_version" in data else None
                if version != FORMAT_VERSION:
                    raise ClipFormatError(
                        f"{path}: clip format version {version}, expected {FORMAT_VERSION}"
                    )
                missing = [f.name for f in fields(cls) if f.name not in data]
                if missing:
                    raise ClipFormatError(f"{path}: incomplete clip, missing {missing}")
                clip = cls(**{f.name: data[f.name] for f in fields(cls)})
        except (OSError, zipfile.BadZipFile, ValueError, EOFError) as error:
            if isinstance(error, ClipFormatError):
                raise
            raise ClipFormatError(f"{path}: not a readable clip ({error})") from None
        if clip.frame_box_start.shape != (clip.frames + 1,) or int(clip.frame_box_start[-1]) != (
            clip.boxes
        ):
            raise ClipFormatError(f"{path}: frame_box_start does not match the boxes")
        return clip


def record(sim: HighwaySimulation, duration_s: float) -> Clip:
    """Step ``sim`` for ``duration_s`` and record every frame."""
    frames = round(duration_s / sim.world.step_s)
    if frames < 1:
        raise ValueError(f"duration_s = {duration_s}: a clip needs at least one frame")
    consumed0, regenerated0 = sim.battery_energy_wh()
    ego_rows, raw = [], []
    for _ in range(frames):
        sim.step()
        ego_rows.append(ego_row(sim.time_s, sim.ego_state()))
        raw.append(sim.neighbours())
    consumed1, regenerated1 = sim.battery_energy_wh()
    ego_table = np.asarray(ego_rows, dtype=np.float64)
    return _assemble(
        sim.world.sensor,
        ego_table,
        raw,
        np.asarray(sim.measured_density),
        np.array([consumed1 - consumed0, regenerated1 - regenerated0]),
    )


def ego_row(time_s: float, ego: EgoState) -> tuple[float, ...]:
    """One row of the ego table that :func:`record` and :func:`snapshot` assemble."""
    return (
        time_s,
        *ego.xy,
        ego.heading_rad,
        ego.speed_mps,
        ego.accel_mps2,
        ego.lane,
        ego.lateral_offset_m,
        ego.road_position_m,
    )


def snapshot(
    sensor: SensorConfig,
    time_s: float,
    ego: EgoState,
    neighbours: Neighbours,
    *,
    with_occlusion: bool = True,
) -> Clip:
    """The current frame as a one-frame clip: what closed-loop perception sees now.

    Any simulator that gives the ego's state and its neighbours in a global frame (SUMO,
    highway-env) yields the same clip fields as a recorded clip. Occlusion (ray casting,
    the costly part) is only needed where a detector emulator runs; without it,
    ``box_occlusion`` is 0.
    """
    row = np.asarray([ego_row(time_s, ego)], dtype=np.float64)
    kept, centre, size_wlh, yaw, velocity, distance, hidden = one_frame_boxes(
        row[0, 1:3],
        float(row[0, 3]),
        np.ascontiguousarray(neighbours.front_xy, dtype=np.float64).reshape(-1, 2),
        np.ascontiguousarray(neighbours.heading_rad, dtype=np.float64),
        np.ascontiguousarray(neighbours.size_lwh, dtype=np.float64).reshape(-1, 3),
        np.ascontiguousarray(neighbours.speed_mps, dtype=np.float64),
        np.ascontiguousarray(neighbours.lateral_speed_mps, dtype=np.float64),
        float(sensor.range_m),
        int(sensor.occlusion_rays),
        float(sensor.height_m),
        bool(with_occlusion),
    )
    return Clip(
        **_ego_columns(row),
        frame_box_start=np.array([0, len(kept)], dtype=np.int64),
        box_center=centre,
        box_size_wlh=size_wlh,
        box_yaw_rad=yaw,
        box_velocity=velocity,
        box_class=np.asarray(neighbours.vehicle_class)[kept],
        box_track=np.asarray(neighbours.track)[kept],
        box_distance_m=distance,
        box_occlusion=hidden,
        density_measured=np.zeros(0, dtype=np.float32),
        ego_battery_wh=np.zeros(2),
    )


def _ego_columns(ego: NDArray) -> dict[str, NDArray]:
    """The clip's per-frame ego fields from the rows of ego_row()."""
    return {
        "time_s": ego[:, 0],
        "ego_xy": ego[:, 1:3],
        "ego_heading_rad": ego[:, 3],
        "ego_speed_mps": ego[:, 4],
        "ego_accel_mps2": ego[:, 5],
        "ego_lane": ego[:, 6].astype(np.int8),
        "ego_lateral_offset_m": ego[:, 7],
        "ego_road_position_m": ego[:, 8],
    }


def _assemble(
    sensor: SensorConfig,
    ego: NDArray,
    raw: list,
    density: NDArray,
    battery: NDArray,
    *,
    with_occlusion: bool = True,
) -> Clip:
    counts = np.array([len(n.track) for n in raw])
    frame_of = np.repeat(np.arange(len(raw)), counts)
    names = (
        "track",
        "vehicle_class",
        "size_lwh",
        "front_xy",
        "heading_rad",
        "speed_mps",
        "lateral_speed_mps",
    )
    if len(raw) == 1:  # a snapshot (closed loop, every frame): nothing to concatenate
        cat = {name: np.asarray(getattr(raw[0], name)) for name in names}
    else:
        cat = {
            name: np.concatenate([getattr(n, name) for n in raw])
            if counts.sum()
            else np.zeros((0,) + getattr(raw[0], name).shape[1:], getattr(raw[0], name).dtype)
            for name in names
        }
    ego_xy, ego_heading = ego[:, 1:3], ego[:, 3]
    centre, yaw, velocity = to_ego_frame(
        ego_xy[frame_of],
        ego_heading[frame_of],
        cat["front_xy"],
        cat["heading_rad"],
        cat["size_lwh"][:, 0],
        cat["speed_mps"],
        cat["lateral_speed_mps"],
    )
    distance = np.linalg.norm(centre, axis=1)
    keep = distance <= sensor.range_m
    frame_of, centre, yaw, velocity, distance = (
        frame_of[keep],
        centre[keep],
        yaw[keep],
        velocity[keep],
        distance[keep],
    )
    size_lwh = cat["size_lwh"][keep]
    starts = np.zeros(len(raw) + 1, dtype=np.int64)
    np.cumsum(np.bincount(frame_of, minlength=len(raw)), out=starts[1:])
    if with_occlusion:
        hidden = occlusion(starts, centre, yaw, size_lwh, sensor.height_m, sensor.occlusion_rays)
    else:
        hidden = np.zeros(len(frame_of))
    return Clip(
        **_ego_columns(ego),
        frame_box_start=starts,
        box_center=np.column_stack([centre, size_lwh[:, 2] / 2.0]).astype(np.float32),
        box_size_wlh=size_lwh[:, [1, 0, 2]].astype(np.float32),
        box_yaw_rad=yaw.astype(np.float32),
        box_velocity=velocity.astype(np.float32),
        box_class=cat["vehicle_class"][keep],
        box_track=cat["track"][keep],
        box_distance_m=distance.astype(np.float32),
        box_occlusion=hidden.astype(np.float32),
        density_measured=density.astype(np.float32),
        ego_battery_wh=battery,
    )
