"""The real-data path: detector results files in nuScenes format, ground truth from nuScenes.

Per model, a detection results JSON as the SparseBEV and BEVFusion repositories write it
(``{"meta": {...}, "results": {sample_token: [box, ...]}}``, each box with translation,
size, rotation, velocity, detection_name, detection_score, attribute_name), and the ground
truth of a nuScenes split read with nuscenes-devkit (``load_gt``, ``add_center_dist``,
``filter_eval_boxes``), give the same knob evaluation as the emulated world: vehicle NDS
over every sample (skipped ones filled), FLOPs per second from the zoo's cost, Ene-P over
the ego's distance. Samples play the role of frames, at nuScenes' 2 Hz; ``linear`` filling
moves boxes by the results' velocities. The ``prediction`` knob needs 20 Hz tracks (its
predictor is trained on them) and is refused here.

Boxes stay in nuScenes' global frame, as the devkit evaluates them: the 50 m filter is its
``ego_dist`` from each sample's ego pose and match distances its ``center_distance`` on the
global coordinates, with the same float operations (enead.perception.nds), so a box on the
range circle or at a match threshold counts as the devkit counts it.

Bad files fail with a message naming the record: malformed JSON (with its line), a missing
or malformed field, an unknown class, a NaN outside a velocity (the devkit accepts a NaN velocity
and skips its error, as here), more than 500 boxes in a sample, a sample token of the split
without an entry.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from enead.config.schemas import DeviceProfile
from enead.energy.perception import fp32_equivalent_flops
from enead.perception.configuration import Configuration, ConfigurationResult, expand_rows
from enead.perception.configuration import key_frames as knob_key_frames
from enead.perception.nds import ATTRIBUTES, CLASS_RANGE_M, VEHICLE_CLASSES, Boxes
from enead.perception.zoo import PerceptionConfig

FIELDS = {"translation": 3, "size": 3, "rotation": 4, "velocity": 2}
# The devkit's loader refuses a sample with more boxes (load_prediction's max_boxes_per_sample,
# 500 in its detection config), and accepts a NaN velocity (its error is then skipped).
MAX_BOXES_PER_SAMPLE = 500
MAY_BE_NAN = ("velocity",)


class ResultsFileError(ValueError):
    """A results file that cannot be used; the message names the file and the record."""


def _yaw(quaternion: list[float]) -> float:
    """Yaw of a (w, x, y, z) quaternion, as the devkit's quaternion_yaw."""
    w, x, y, z = quaternion
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def read_results(path: str | Path) -> dict[str, list[dict]]:
    """The ``results`` mapping of a nuScenes detection results file, every record checked."""
    from nuscenes.eval.detection.constants import DETECTION_NAMES

    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except OSError as error:
        raise ResultsFileError(f"{path}: cannot read it ({error.strerror})") from None
    except json.JSONDecodeError as error:
        raise ResultsFileError(
            f"{path}: malformed JSON at line {error.lineno}, column {error.colno}: {error.msg}"
        ) from None
    if not isinstance(data, dict) or not isinstance(data.get("results"), dict):
        raise ResultsFileError(
            f"{path}: expected an object with a 'results' mapping of sample "
            "tokens to lists of boxes"
        )
    for token, boxes in data["results"].items():
        if not isinstance(boxes, list):
            raise ResultsFileError(f"{path}: results[{token!r}] is not a list of boxes")
        if len(boxes) > MAX_BOXES_PER_SAMPLE:
            raise ResultsFileError(
                f"{path}: results[{token!r}] has {len(boxes)} boxes; nuScenes allows at most "
                f"{MAX_BOXES_PER_SAMPLE} per sample (the devkit's loader refuses more)"
            )
        for index, box in enumerate(boxes):
            where = f"{path}: results[{token!r}][{index}]"
            if not isinstance(box, dict):
                raise ResultsFileError(f"{where} is not an object")
            for field, size in FIELDS.items():
                value = box.get(field)
                if not isinstance(value, list) or len(value) != size:
                    raise ResultsFileError(
                        f"{where}: '{field}' must be a list of {size} numbers, got {value!r}"
                    )
                nan_ok = field in MAY_BE_NAN
                if not all(_number(v, nan_ok) for v in value):
                    allowed = "a finite number or NaN" if nan_ok else "finite numbers"
                    raise ResultsFileError(f"{where}: '{field}' must hold {allowed}: {value}")
            if box.get("detection_name") not in DETECTION_NAMES:
                raise ResultsFileError(
                    f"{where}: unknown class {box.get('detection_name')!r};"
                    f" nuScenes detection classes: {list(DETECTION_NAMES)}"
                )
            score = box.get("detection_score")
            if not isinstance(score, int | float) or not math.isfinite(score):
                raise ResultsFileError(
                    f"{where}: 'detection_score' must be a finite number, got {score!r}"
                )
            if any(s <= 0 for s in box["size"]):
                raise ResultsFileError(f"{where}: 'size' must be positive, got {box['size']}")
    return data["results"]


def _number(value: object, nan_ok: bool) -> bool:
    if not isinstance(value, int | float) or isinstance(value, bool):
        return False
    return math.isfinite(value) or (nan_ok and math.isnan(value))


@dataclass
class Scene:
    """A nuScenes scene as a sequence of frames (its samples, in time order)."""

    name: str
    sample_tokens: list[str]
    time_s: NDArray
    ego_xy: NDArray
    ego_heading_rad: NDArray

    @property
    def frames(self) -> int:
        return len(self.sample_tokens)


def fill_linear_global(scene: Scene, key: Boxes, key_of_frame: NDArray) -> Boxes:
    """Every sample's boxes: its key sample's detections moved at their own velocity, in the
    global frame (a box whose velocity nuScenes does not know stays where it was seen)."""
    rows, target = expand_rows(key, key_of_frame)
    dt = scene.time_s[target] - scene.time_s[key.frame[rows]]
    moved = key.translation[rows].copy()
    moved[:, :2] += np.nan_to_num(key.velocity[rows]) * dt[:, None]
    return Boxes(
        target,
        moved,
        key.size_wlh[rows],
        key.yaw[rows],
        key.velocity[rows],
        key.class_id[rows],
        key.attribute[rows],
        key.score[rows],
    )


class NuScenesBackend:
    """Knob evaluation on a nuScenes split from detector results files."""

    def __init__(
        self,
        dataroot: str | Path,
        version: str,
        split: str,
        zoo: PerceptionConfig,
        device: DeviceProfile,
    ) -> None:
        from nuscenes import NuScenes
        from nuscenes.eval.common.loaders import add_center_dist, filter_eval_boxes, load_gt
        from nuscenes.eval.detection.data_classes import DetectionBox

        self.zoo, self.device = zoo, device
        self.nusc = NuScenes(version=version, dataroot=str(dataroot), verbose=False)
        gt = load_gt(self.nusc, split, DetectionBox, verbose=False)
        gt = add_center_dist(self.nusc, gt)
        self.class_range = {name: CLASS_RANGE_M for name in _all_classes()}
        self.gt_eval = filter_eval_boxes(self.nusc, gt, self.class_range, verbose=False)
        self.scenes = self._scenes(set(gt.sample_tokens))
        self.gt = self.ground_truth()

    def ground_truth(self) -> list[Boxes]:
        """Per scene, the devkit's filtered ground truth (``gt_eval``) as vehicle Boxes (global
        frame)."""
        return [
            self._boxes(
                scene, {t: [b.serialize() for b in self.gt_eval[t]] for t in scene.sample_tokens}
            )
            for scene in self.scenes
        ]

    def _scenes(self, tokens: set[str]) -> list[Scene]:
        scenes = []
        for record in self.nusc.scene:
            token, samples = record["first_sample_token"], []
            while token:
                sample = self.nusc.get("sample", token)
                if token in tokens:
                    samples.append(sample)
                token = sample["next"]
            if not samples:
                continue
            poses = [
                self.nusc.get(
                    "ego_pose",
                    self.nusc.get("sample_data", s["data"]["LIDAR_TOP"])["ego_pose_token"],
                )
                for s in samples
            ]
            scenes.append(
                Scene(
                    name=record["name"],
                    sample_tokens=[s["token"] for s in samples],
                    time_s=np.array([s["timestamp"] for s in samples]) / 1e6,
                    ego_xy=np.array([p["translation"][:2] for p in poses], dtype=float),
                    ego_heading_rad=np.array([_yaw(p["rotation"]) for p in poses]),
                )
            )
        return scenes

    def _boxes(self, scene: Scene, per_sample: dict[str, list[dict]]) -> Boxes:
        """Vehicle boxes of the scene's samples (nuScenes box records), in the global frame."""
        rows = []
        for frame, token in enumerate(scene.sample_tokens):
            for box in per_sample.get(token, []):
                name = box["detection_name"]
                if name not in VEHICLE_CLASSES:
                    continue  # vehicle NDS: cars, trucks and buses
                attribute = box.get("attribute_name") or ""
                rows.append(
                    (
                        frame,
                        box["translation"],
                        box["size"],
                        _yaw(box["rotation"]),
                        box["velocity"],
                        VEHICLE_CLASSES.index(name),
                        ATTRIBUTES.index(attribute) if attribute in ATTRIBUTES else 0,
                        float(box["detection_score"]),
                    )
                )
        if not rows:
            return Boxes(
                np.zeros(0, int),
                np.zeros((0, 3)),
                np.ones((0, 3)),
                np.zeros(0),
                np.zeros((0, 2)),
                np.zeros(0, int),
                np.zeros(0, int),
                np.zeros(0),
            )
        return Boxes(
            np.array([r[0] for r in rows]),
            np.array([r[1] for r in rows], dtype=float),
            np.array([r[2] for r in rows], dtype=float),
            np.array([r[3] for r in rows], dtype=float),
            # NaN where nuScenes does not know a velocity: its error is skipped, as the devkit's
            np.array([r[4] for r in rows], dtype=float),
            np.array([r[5] for r in rows]),
            np.array([r[6] for r in rows]),
            np.array([r[7] for r in rows]),
        )

    def detections(self, path: str | Path) -> list[Boxes]:
        """Per scene, the results file's vehicle boxes (global frame), checked."""
        results = read_results(path)
        split = {t for scene in self.scenes for t in scene.sample_tokens}
        missing = sorted(split - set(results))
        if missing:
            raise ResultsFileError(
                f"{path}: sample token {missing[0]!r} of the split has no "
                f"entry ({len(missing)} missing)"
            )
        extra = sorted(set(results) - split)
        if extra:
            raise ResultsFileError(f"{path}: sample token {extra[0]!r} is not in the split")
        return [self._boxes(scene, results) for scene in self.scenes]

    def evaluate(
        self, configuration: Configuration, results: dict[str, str | Path]
    ) -> ConfigurationResult:
        """A configuration on the split: ``results`` maps model names to results files."""
        if configuration.interpolation == "prediction" and configuration.skip > 0:
            raise ValueError(
                "interpolation 'prediction' needs 20 Hz tracks; nuScenes results "
                "come at 2 Hz: use 'linear' on the results-file backend"
            )
        model = self.zoo.model(configuration.model)
        if model.branches:
            raise ValueError(f"{model.name} is gated per condition; give its branches' files")
        if model.name not in results:
            raise ValueError(f"no results file for model {model.name!r}; have {sorted(results)}")
        detections = self.detections(results[model.name])
        filled, frames, runs, seconds, distance_km = [], [], 0, 0.0, 0.0
        for scene, det in zip(self.scenes, detections, strict=True):
            mask, key_of_frame = knob_key_frames(scene.frames, configuration.skip)
            key = det.select(mask[det.frame])
            filled.append(
                det if configuration.skip == 0 else fill_linear_global(scene, key, key_of_frame)
            )
            frames.append(scene.frames)
            runs += int(mask.sum())
            interval = float(np.median(np.diff(scene.time_s))) if scene.frames > 1 else 0.5
            seconds += scene.frames * interval
            distance_km += float(np.sum(np.hypot(*np.diff(scene.ego_xy, axis=0).T))) / 1000.0
        flops = fp32_equivalent_flops(
            model.cost.gflops_per_run * 1e9 * runs, model.cost.precision, self.device
        )
        origin_xy = np.concatenate([scene.ego_xy for scene in self.scenes])  # per sample
        return ConfigurationResult.score(
            configuration,
            self.gt,
            filled,
            frames,
            flops,
            seconds,
            distance_km,
            self.device,
            origin_xy=origin_xy,
        )


def _all_classes() -> list[str]:
    from nuscenes.eval.detection.constants import DETECTION_NAMES

    return list(DETECTION_NAMES)
