"""Experiment ``scenarios``: build (or reuse) the scenario dataset of the traffic world.

``python -m enead.train +experiment=scenarios`` draws the scenarios from the seed, generates
the missing clips in worker processes (libsumo holds one simulation per process) with a
progress bar, verifies the cached ones, and reports counts per condition x severity x
density band, the densities measured around the ego, boxes per frame and generation speed.
It then cuts the difficulty levels once (config group ``levels``, enead.perception.levels)
and writes them to ``levels.json`` in the run directory: the one artefact every later
stage reads (``levels.file``).
"""

from __future__ import annotations

import csv
import logging
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from enead.config.schemas import spec
from enead.utils.run import RunContext
from enead.world.config import VEHICLE_CLASSES, WorldConfig
from enead.world.dataset import build_dataset
from enead.world.scenario import ScenarioSetSettings

log = logging.getLogger(__name__)

CONFIG_KEY = "scenarios"


@dataclass
class Settings(ScenarioSetSettings):
    workers: int = spec(
        2, help="worker processes (0 = in this process, for debugging)", min=0, max=256
    )
    plot: bool = spec(True, help="write scenarios.png")


def _progress_bar(what: str):
    """build_dataset's progress(done, total) as a Progress: a bar and train.log lines."""
    from enead.utils.progress import Progress

    progress = None

    def update(done: int, total: int) -> None:
        nonlocal progress
        if progress is None:
            progress = Progress(total, what, "scenarios")
        progress.advance_to(done)
        if done == total:
            progress.close()

    return update


def run(context: RunContext, settings: Settings) -> dict[str, Any]:
    world: WorldConfig = context.shared["world"]
    dataset, stats = build_dataset(
        world,
        settings,
        context.seed,
        context.shared["energy"],
        context.cfg.paths.cache_dir,
        workers=settings.workers,
        progress=_progress_bar("generating clips"),
    )
    log.info(
        "dataset: %d scenarios (%d reused, %d generated) -> %s",
        len(dataset),
        stats["reused"],
        stats["generated"],
        dataset.manifest_path,
    )
    tally = _Tally.of(dataset)
    _write_csv(context.output_dir / "scenarios.csv", tally.rows)
    total_frames = sum(r.frames for r in dataset)
    metrics: dict[str, Any] = {
        "manifest": str(dataset.manifest_path),
        "scenarios": len(dataset),
        "frames": total_frames,
        "boxes": int(sum(r.boxes for r in dataset)),
        "split": {
            name: {
                "scenarios": len(dataset.split(name)),
                "frames": sum(r.frames for r in dataset.split(name)),
            }
            for name in ("train", "test")
        },
        "per_condition": dict(sorted(tally.per_condition.items())),
        "density": tally.density(),
        "boxes_per_frame": float(sum(r.boxes for r in dataset) / max(total_frames, 1)),
        "class_share": tally.class_share(),
        "occlusion": tally.occlusion_summary(),
        "generation": _generation(stats, settings.workers),
    }
    metrics["levels"] = _write_levels(context, list(dataset))
    if settings.plot:
        _plot(context.output_dir / "scenarios.png", tally.per_band)
    return metrics


@dataclass
class _Tally:
    """The dataset counted once: scenarios and frames per condition, density per band,
    occlusion, vehicle classes, and one CSV row per scenario."""

    per_condition: dict
    per_band: dict
    occlusion: np.ndarray
    classes: np.ndarray
    rows: list

    @classmethod
    def of(cls, dataset) -> _Tally:
        per_condition: dict = defaultdict(lambda: {"scenarios": 0, "frames": 0})
        per_band: dict = defaultdict(lambda: defaultdict(list))
        occlusion_all, classes = [], np.zeros(len(VEHICLE_CLASSES), dtype=np.int64)
        rows = []
        for record in dataset:
            s = record.spec
            label = f"{s.condition}/{s.severity}/{s.density_band}"
            per_condition[label]["scenarios"] += 1
            per_condition[label]["frames"] += record.frames
            band = per_band[s.density_band]
            band["target"].append(s.density_veh_per_km_lane)
            band["measured"].append(record.density_mean)
            band["relative_error"].append(
                abs(record.density_mean - s.density_veh_per_km_lane) / s.density_veh_per_km_lane
            )
            band["boxes_per_frame"].append(record.boxes / record.frames)
            clip = record.load()
            occlusion_all.append(clip.box_occlusion)
            classes += np.bincount(clip.box_class, minlength=len(VEHICLE_CLASSES))
            rows.append(_row(record))
        occlusion = np.concatenate(occlusion_all) if occlusion_all else np.zeros(0)
        return cls(per_condition, per_band, occlusion, classes, rows)

    def density(self) -> dict[str, Any]:
        return {
            band: {
                "scenarios": len(values["target"]),
                "target_mean": float(np.mean(values["target"])),
                "measured_mean": float(np.mean(values["measured"])),
                "relative_error_mean": float(np.mean(values["relative_error"])),
                "relative_error_max": float(np.max(values["relative_error"])),
                "boxes_per_frame": float(np.mean(values["boxes_per_frame"])),
            }
            for band, values in sorted(self.per_band.items())
        }

    def class_share(self) -> dict[str, float]:
        total = max(self.classes.sum(), 1)
        return {name: float(self.classes[i] / total) for i, name in enumerate(VEHICLE_CLASSES)}

    def occlusion_summary(self) -> dict[str, float]:
        occlusion = self.occlusion
        return {
            "mean": float(occlusion.mean()) if occlusion.size else 0.0,
            "share_over_half": float((occlusion > 0.5).mean()) if occlusion.size else 0.0,
        }


def _row(record) -> dict[str, Any]:
    s = record.spec
    return {
        **{k: getattr(s, k) for k in s.__dataclass_fields__},
        "density_band": s.density_band,
        "density_measured": record.density_mean,
        "density_measured_std": record.density_std,
        "frames": record.frames,
        "boxes": record.boxes,
        "file": record.path.name,
    }


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    with open(path, "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _generation(stats: dict[str, Any], workers: int) -> dict[str, Any]:
    generated = stats["generated_records"]
    frames_generated = sum(r["frames"] for r in generated)
    return {
        "reused": stats["reused"],
        "generated": stats["generated"],
        "workers": workers,
        "frames_per_s_per_worker": (
            frames_generated / sum(r["generation_s"] for r in generated) if generated else None
        ),
    }


def _write_levels(context: RunContext, records) -> dict[str, Any]:
    """Cut the levels from this dataset (or read ``levels.file``) into <run>/levels.json."""
    from enead.perception.levels import Levels, levels_for
    from enead.utils.run import write_json_atomic

    world = context.shared["world"]
    levels = levels_for(
        records,
        context.shared["perception"],
        context.shared["levels"],
        context.seed,
        world.step_s,
        context.cfg.paths.cache_dir,
        "+experiment=scenarios",
    )
    target = context.output_dir / "levels.json"
    write_json_atomic(target, levels.data)
    written = Levels.load(target)
    for row in written.data["per_level"]:
        log.info(
            "level %d: %d scenarios, expected NDS %s (emulated), kinds %s",
            row["level"],
            row["scenarios"],
            "n/a" if row["nds_mean"] is None else f"{row['nds_mean']:.3f}",
            ", ".join(row["kinds"]),
        )
    return written.summary()


def _plot(path, per_band) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_density, ax_boxes) = plt.subplots(1, 2, figsize=(10, 4))
    for band, values in sorted(per_band.items()):
        ax_density.scatter(values["target"], values["measured"], s=14, label=band)
        ax_boxes.scatter(values["measured"], values["boxes_per_frame"], s=14, label=band)
    top = max(max(v["target"] + v["measured"]) for v in per_band.values()) * 1.05
    ax_density.plot([0, top], [0, top], color="gray", lw=0.8)
    for limit in (10, 30):
        ax_density.axvline(limit, color="gray", lw=0.5, ls=":")
    ax_density.set_xlabel("target density [veh/km/lane]")
    ax_density.set_ylabel("measured around the ego [veh/km/lane]")
    ax_density.set_title("density held by the window controller")
    ax_density.legend()
    ax_boxes.set_xlabel("measured density [veh/km/lane]")
    ax_boxes.set_ylabel("ground-truth boxes per frame (50 m)")
    ax_boxes.set_title("what the sensor sees")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
