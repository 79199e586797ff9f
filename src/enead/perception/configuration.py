"""Perception configurations: which model runs, how many frames it skips, how gaps are filled.

A configuration is a point of the knob space (conf/knobs/): ``model`` (a zoo name), ``skip``
(frames skipped before the next run, at 20 Hz) and ``interpolation`` (``linear``: the last
detections moved at their own velocity; ``prediction``: a learned trajectory predictor on
tracks, enead.perception.prediction). ``evaluate(configuration, scenarios)`` returns vehicle
NDS over every 20 Hz frame, skipped ones included, FLOPs per second and Ene-P.

Emulated detections are computed once per (model, clip, condition) for every frame and cached
(in memory, and on disk under paths.cache_dir), so the configurations of a level share their
detector runs: a configuration only picks its key frames and fills the rest.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import zipfile
from collections import OrderedDict
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from enead.config.schemas import DeviceProfile
from enead.energy.perception import ene_p_kwh_per_100km, fp32_equivalent_flops
from enead.perception.emulator import emulate, ground_truth
from enead.perception.nds import BOX_FIELDS, Boxes, concat_frames, vehicle_metrics
from enead.perception.zoo import PerceptionConfig, PerceptionModel
from enead.utils.run import atomic_target, stream_seed
from enead.world.clip import Clip
from enead.world.dataset import ScenarioRecord

log = logging.getLogger(__name__)

KNOWN_KNOBS = ("model", "skip", "interpolation")
INTERPOLATIONS = ("linear", "prediction")
FIELDS = ("frame", "translation", "size_wlh", "yaw", "velocity", "class_id", "attribute", "score")


@dataclass(frozen=True)
class Configuration:
    model: str
    skip: int
    interpolation: str

    @classmethod
    def from_knobs(
        cls, knobs: dict[str, Any], zoo: PerceptionConfig, skip_values: list[int] | None = None
    ) -> Configuration:
        unknown = sorted(set(knobs) - set(KNOWN_KNOBS))
        if unknown:
            raise ValueError(
                f"unknown knob {unknown[0]!r}; the evaluator knows {list(KNOWN_KNOBS)}"
            )
        missing = sorted(set(KNOWN_KNOBS) - set(knobs))
        if missing:
            raise ValueError(f"configuration {knobs} lacks knob {missing[0]!r}")
        zoo.model(str(knobs["model"]))  # names the zoo when unknown
        skip = knobs["skip"]
        if isinstance(skip, bool) or not isinstance(skip, int | np.integer) or skip < 0:
            raise ValueError(f"skip = {skip!r}: frames skipped must be an integer >= 0")
        if skip_values is not None and skip not in skip_values:
            raise ValueError(f"skip = {skip} is outside the knob space {list(skip_values)}")
        if knobs["interpolation"] not in INTERPOLATIONS:
            raise ValueError(
                f"interpolation {knobs['interpolation']!r} is unknown; allowed: "
                f"{list(INTERPOLATIONS)}"
            )
        return cls(str(knobs["model"]), int(skip), str(knobs["interpolation"]))


@dataclass
class ConfigurationResult:
    configuration: Configuration
    vehicle_nds: float
    map: float
    flops_per_s: float  # FP32-equivalent
    ene_p_kwh_per_100km: float
    frames: int
    distance_km: float
    draws: int = 1  # emulator draws averaged
    vehicle_nds_sem: float | None = None  # std of the mean over the draws (None: one draw)

    @classmethod
    def mean_of(cls, results: list[ConfigurationResult]) -> ConfigurationResult:
        """The mean of one configuration's results over independent emulator draws, with the
        mean NDS's standard error (sample std over the draws / sqrt(draws))."""
        if not results:
            raise ValueError("no draws to average")
        if len(results) == 1:
            return results[0]
        nds = np.array([r.vehicle_nds for r in results])
        first = results[0]
        return cls(
            configuration=first.configuration,
            vehicle_nds=float(nds.mean()),
            map=float(np.mean([r.map for r in results])),
            flops_per_s=float(np.mean([r.flops_per_s for r in results])),
            ene_p_kwh_per_100km=float(np.mean([r.ene_p_kwh_per_100km for r in results])),
            frames=first.frames,
            distance_km=first.distance_km,
            draws=len(results),
            vehicle_nds_sem=float(nds.std(ddof=1) / np.sqrt(len(results))),
        )

    @classmethod
    def score(
        cls,
        configuration: Configuration,
        gts: list[Boxes],
        detections: list[Boxes],
        frames: list[int],
        flops: float,
        seconds: float,
        distance_km: float,
        device: DeviceProfile,
        origin_xy: NDArray | None = None,
    ) -> ConfigurationResult:
        """Vehicle NDS over all frames of the sequences, and the cost of ``flops``;
        ``origin_xy``: the ego's (x, y) per frame (sequences concatenated) for boxes in a
        global frame (enead.perception.nds.vehicle_metrics)."""
        gt, n = concat_frames(gts, frames)
        det, _ = concat_frames(detections, frames)
        metrics = vehicle_metrics(gt, det, n, origin_xy)
        return cls(
            configuration=configuration,
            vehicle_nds=metrics.nds,
            map=metrics.mean_ap,
            flops_per_s=flops / seconds,
            ene_p_kwh_per_100km=ene_p_kwh_per_100km(flops, distance_km, device),
            frames=n,
            distance_km=distance_km,
        )

    def summary(self) -> dict[str, Any]:
        return {
            **asdict(self.configuration),
            "vehicle_nds": self.vehicle_nds,
            "map": self.map,
            "flops_per_s": self.flops_per_s,
            "ene_p_kwh_per_100km": self.ene_p_kwh_per_100km,
            "frames": self.frames,
            "distance_km": self.distance_km,
            "draws": self.draws,
            "vehicle_nds_sem": self.vehicle_nds_sem,
        }


def emulator_hash(model: PerceptionModel) -> str:
    payload = json.dumps(asdict(model.emulator), sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:12]


class DetectionCache:
    """Emulated detections per (model, clip, condition): memory first, then disk."""

    def __init__(self, cache_dir: str | Path | None, seed: int, memory_items: int = 512) -> None:
        self.folder = Path(cache_dir) / "detections" if cache_dir else None
        self.seed = seed
        self.memory: OrderedDict[tuple, Boxes] = OrderedDict()
        self.memory_items = memory_items
        self.emulations = 0  # detector runs actually computed (not cached)

    def get(
        self, model: PerceptionModel, record: ScenarioRecord, clip: Clip, draw: int = 0
    ) -> Boxes:
        """The detections of emulator draw ``draw`` (0: the run's own draw, as ever; draw k
        > 0: an independent random stream under the same seed)."""
        spec = record.spec
        key: tuple = (
            model.name,
            emulator_hash(model),
            record.sha256,
            spec.condition,
            spec.severity,
            self.seed,
        )
        stream: tuple = ("detector", model.name, record.sha256)
        if draw:  # draw 0 keeps the key and the random stream it always had
            key, stream = (*key, "draw", draw), (*stream, "draw", draw)
        if key in self.memory:
            self.memory.move_to_end(key)
            return self.memory[key]
        path = None
        if self.folder is not None:
            name = hashlib.sha256(repr(key).encode()).hexdigest()[:20]
            path = self.folder / f"{model.name}-{name}.npz"
            if path.is_file():
                try:
                    with np.load(path) as data:
                        boxes = Boxes(*(data[f] for f in BOX_FIELDS))
                    self._remember(key, boxes)
                    return boxes
                except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError):
                    # unreadable (a truncated npz is a BadZipFile): recompute and rewrite
                    log.warning("cached detections %s are unreadable: recomputing them", path)
                    path.unlink(missing_ok=True)
        rng = np.random.default_rng(stream_seed(self.seed, *stream))
        boxes = emulate(clip, spec.condition, spec.severity, model.emulator, rng)
        self.emulations += 1
        if path is not None:
            with atomic_target(path) as tmp, tmp.open("wb") as stream:
                np.savez(stream, **{f: getattr(boxes, f) for f in BOX_FIELDS})
        self._remember(key, boxes)
        return boxes

    def _remember(self, key: tuple, boxes: Boxes) -> None:
        self.memory[key] = boxes
        while len(self.memory) > self.memory_items:
            self.memory.popitem(last=False)


def ego_motion(clip: Clip, source: NDArray, target: NDArray) -> tuple[NDArray, NDArray]:
    """Rotation angle and translation taking ego-frame coordinates of frame ``source`` into
    the ego frame of frame ``target`` (per pair), from the ego's odometry."""
    heading_s, heading_t = clip.ego_heading_rad[source], clip.ego_heading_rad[target]
    delta = clip.ego_xy[source] - clip.ego_xy[target]  # source origin in global, from target
    cos_t, sin_t = np.cos(heading_t), np.sin(heading_t)
    shift = np.column_stack(
        [cos_t * delta[:, 0] + sin_t * delta[:, 1], -sin_t * delta[:, 0] + cos_t * delta[:, 1]]
    )
    return heading_s - heading_t, shift


def expand_rows(key: Boxes, key_of_frame: NDArray) -> tuple[NDArray, NDArray]:
    """(key row, frame) pairs: every key detection repeated for each frame it stands in for."""
    frames = len(key_of_frame)
    counts = np.bincount(key.frame, minlength=frames)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    per_frame = counts[key_of_frame]
    within = np.arange(per_frame.sum()) - np.repeat(np.cumsum(per_frame) - per_frame, per_frame)
    return np.repeat(starts[key_of_frame], per_frame) + within, np.repeat(
        np.arange(frames), per_frame
    )


def fill_linear(clip: Clip, key: Boxes, key_of_frame: NDArray) -> Boxes:
    """Every frame's boxes: its key frame's detections moved at their own velocity.

    ``clip`` is anything with per-frame ``time_s``, ``ego_xy`` and ``ego_heading_rad`` (a
    traffic-world clip, or a nuScenes scene of the results-file backend).

    Positions move in the global frame (constant velocity) and are expressed in each frame's
    ego frame (the ego's own odometry), velocities are rotated into it.
    """
    rows, target = expand_rows(key, key_of_frame)
    source = key.frame[rows]
    dt = clip.time_s[target] - clip.time_s[source]
    angle, shift = ego_motion(clip, source, target)
    cos, sin = np.cos(angle), np.sin(angle)
    # a box whose velocity nuScenes does not know (NaN) stays where it was seen
    moved = key.translation[rows, :2] + np.nan_to_num(key.velocity[rows]) * dt[:, None]
    xy = np.column_stack(
        [
            cos * moved[:, 0] - sin * moved[:, 1] + shift[:, 0],
            sin * moved[:, 0] + cos * moved[:, 1] + shift[:, 1],
        ]
    )
    v = key.velocity[rows]
    velocity = np.column_stack([cos * v[:, 0] - sin * v[:, 1], sin * v[:, 0] + cos * v[:, 1]])
    yaw = (key.yaw[rows] + angle + np.pi) % (2 * np.pi) - np.pi
    return Boxes(
        target,
        np.column_stack([xy, key.translation[rows, 2]]),
        key.size_wlh[rows],
        yaw,
        velocity,
        key.class_id[rows],
        key.attribute[rows],
        key.score[rows],
    )


def key_frames(frames: int, skip: int) -> tuple[NDArray, NDArray]:
    """(key-frame mask, the key frame each frame takes its detections from)."""
    key_of_frame = (np.arange(frames) // (skip + 1)) * (skip + 1)
    mask = np.zeros(frames, dtype=bool)
    mask[key_of_frame] = True
    return mask, key_of_frame


class ConfigurationEvaluator:
    """Evaluates configurations on a fixed set of scenarios, sharing detector runs."""

    def __init__(
        self,
        zoo: PerceptionConfig,
        device: DeviceProfile,
        records: list[ScenarioRecord],
        cache_dir: str | Path | None = None,
        seed: int = 0,
        step_s: float = 0.05,
        draws: int = 1,
        target_sem: float | None = None,
        max_draws: int = 32,
    ) -> None:
        if not records:
            raise ValueError("no scenarios to evaluate on")
        _check_draws(draws, target_sem, max_draws)
        self.zoo, self.device, self.step_s, self.draws = zoo, device, step_s, draws
        self.target_sem, self.max_draws = target_sem, max_draws
        self.records = list(records)
        self.clips = [r.load() for r in self.records]
        empty = [
            r.spec.index for r, c in zip(self.records, self.clips, strict=True) if c.frames == 0
        ]
        if empty:
            raise ValueError(f"scenarios {empty} have no frames")
        self.gt = [ground_truth(c) for c in self.clips]
        # what every evaluation scores over: the scenarios' seconds and distance
        self.seconds = sum(clip.frames * step_s for clip in self.clips)
        self.distance_km = sum(
            float(np.sum(clip.ego_speed_mps) * step_s) / 1000.0 for clip in self.clips
        )
        self.cache = DetectionCache(cache_dir, seed)
        from enead.perception.prediction import trained_predictor

        self.predictor = trained_predictor(cache_dir)  # None until one is trained

    def evaluate_many(
        self, configurations: list[Configuration], workers: int = 1
    ) -> list[ConfigurationResult]:
        """Evaluate several configurations, in ``workers`` processes when more than one.

        Worker processes are spawned (not forked: torch and OpenMP dislike forks) and rebuild
        this evaluator from its inputs; detector runs are shared through the disk cache,
        which this process fills first.
        """
        if workers <= 1 or len(configurations) < 2:
            return [self.evaluate(c) for c in configurations]
        if self.cache.folder is None:
            raise ValueError(
                "parallel evaluation shares detections through the disk cache: "
                "give the evaluator a cache_dir"
            )
        for name in sorted({c.model for c in configurations}):  # every detector run, once
            model = self.zoo.model(name)
            for record, clip in zip(self.records, self.clips, strict=True):
                for draw in range(self.draws):
                    self.cache.get(self._branch(model, record), record, clip, draw)
        from concurrent.futures import ProcessPoolExecutor
        from multiprocessing import get_context

        arguments = (
            self.zoo,
            self.device,
            self.records,
            self.cache.folder.parent,
            self.cache.seed,
            self.step_s,
            self.draws,
            self.target_sem,
            self.max_draws,
        )
        chunks = [configurations[i::workers] for i in range(workers)]
        with ProcessPoolExecutor(
            workers, mp_context=get_context("spawn"), initializer=_init_worker, initargs=arguments
        ) as pool:
            parts = list(pool.map(_evaluate_chunk, chunks))
        by_configuration = {r.configuration: r for part in parts for r in part}
        return [by_configuration[c] for c in configurations]

    def _branch(self, model: PerceptionModel, record: ScenarioRecord) -> PerceptionModel:
        if model.branches:
            return self.zoo.model(model.branches[record.spec.condition])
        return model

    def evaluate(self, configuration: Configuration) -> ConfigurationResult:
        """``configuration``'s result, the mean over emulator draws (with the mean NDS's
        standard error where there are several): ``draws`` of them; with ``target_sem``,
        Stein's two-stage rule: those ``draws`` are a pilot whose NDS std ``s`` sets the total,
        ceil((s / target_sem)^2) draws, at least the pilot's and at most ``max_draws``."""
        results = [self.evaluate_draw(configuration, draw) for draw in range(self.draws)]
        if self.target_sem is not None:
            pilot_std = float(np.std([r.vehicle_nds for r in results], ddof=1))
            total = min(
                self.max_draws, max(self.draws, math.ceil((pilot_std / self.target_sem) ** 2))
            )
            results += [self.evaluate_draw(configuration, d) for d in range(self.draws, total)]
        return ConfigurationResult.mean_of(results)

    def evaluate_draw(self, configuration: Configuration, draw: int = 0) -> ConfigurationResult:
        """``configuration``'s result on emulator draw ``draw`` alone."""
        gts, dets, frames, flops = self.filled(configuration, draw)
        return ConfigurationResult.score(
            configuration, gts, dets, frames, flops, self.seconds, self.distance_km, self.device
        )

    def filled(
        self, configuration: Configuration, draw: int = 0
    ) -> tuple[list[Boxes], list[Boxes], list[int], float]:
        """Per scenario the ground truth, ``configuration``'s detections on every frame
        (skipped frames filled) and the frames, from emulator draw ``draw``; and the FLOPs
        (FP32-equivalent) the configuration spends on them."""
        model = self.zoo.model(configuration.model)
        gts, dets, frames = [], [], []
        flops = 0.0
        for record, clip, gt in zip(self.records, self.clips, self.gt, strict=True):
            branch = self._branch(model, record)
            detections = self.cache.get(branch, record, clip, draw)
            mask, key_of_frame = key_frames(clip.frames, configuration.skip)
            key = detections.select(mask[detections.frame])
            extra_flops = 0.0
            if configuration.skip == 0:
                filled = detections  # every frame is a key frame
            elif configuration.interpolation == "linear":
                filled = fill_linear(clip, key, key_of_frame)
            else:
                if self.predictor is None:
                    raise RuntimeError(
                        "interpolation 'prediction' needs the trajectory predictor: train it "
                        "with `python -m enead.train +experiment=predictor`"
                    )
                filled, extra_flops = self.predictor.fill(clip, key, key_of_frame, self.step_s)
            gts.append(gt)
            dets.append(filled)
            frames.append(clip.frames)
            runs = int(mask.sum())
            flops += (
                fp32_equivalent_flops(
                    branch.cost.gflops_per_run * 1e9 * runs, branch.cost.precision, self.device
                )
                + extra_flops
            )
        return gts, dets, frames, flops


def _check_draws(draws: Any, target_sem: Any, max_draws: Any) -> None:
    def integer(value: Any) -> bool:
        return isinstance(value, int | np.integer) and not isinstance(value, bool)

    if not integer(draws) or draws < 1:
        raise ValueError(f"draws = {draws!r}: give an integer >= 1 (emulator draws averaged)")
    if target_sem is None:
        return
    if not target_sem > 0.0:
        raise ValueError(f"target_sem = {target_sem!r}: give a standard error > 0, or None")
    if draws < 2:
        raise ValueError(
            f"draws = {draws} with target_sem: the pilot needs at least 2 draws to measure a std"
        )
    if not integer(max_draws) or max_draws < draws:
        raise ValueError(f"max_draws = {max_draws!r}: give an integer >= draws ({draws})")


_worker: ConfigurationEvaluator | None = None


def _init_worker(*arguments: Any) -> None:
    global _worker
    import torch

    torch.set_num_threads(1)
    _worker = ConfigurationEvaluator(*arguments)


def _evaluate_chunk(configurations: list[Configuration]) -> list[ConfigurationResult]:
    assert _worker is not None
    return [_worker.evaluate(c) for c in configurations]
