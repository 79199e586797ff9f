"""The labelled image dataset of the scenario-difficulty classifier (the paper's three steps).

1. Images: ``images_per_scenario`` frames of each scenario, evenly spaced, rendered as the
   stitched surround view (enead.classifier.render) and degraded by the scenario's weather and
   light at its severity (enead.classifier.corruption).
2. Levels: every scenario takes its kind's difficulty level from the one levels artefact
   (enead.perception.levels: the unified detector's expected NDS over scenes of the same
   condition, severity and density band, cut once from the training scenarios). All images
   of a scenario share its level, and the scenario dataset's 4:1 train/test split is by
   scenario.

Layout under ``<cache_dir>/classifier_images/<dataset key>/``: ``images/<scenario key>/
<frame>.png`` and ``manifest.json`` (written last, atomically). A manifest names every image
with its sha256; a rebuild verifies them and regenerates exactly the scenarios whose files are
missing or changed. docs/classifier.md documents the manifest, which is also how real images
(nuScenes' stitched cameras, for instance) enter: write a manifest of the same format.
"""

from __future__ import annotations

import hashlib
import json
import logging
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from enead.config.schemas import VehicleEnergyParams, spec
from enead.perception.levels import LevelSettings, levels_for
from enead.perception.zoo import PerceptionConfig
from enead.utils.run import atomic_target, stream_seed, write_json_atomic
from enead.world.config import WorldConfig
from enead.world.dataset import ScenarioRecord, build_dataset
from enead.world.scenario import ScenarioSetSettings

log = logging.getLogger(__name__)

MANIFEST_FORMAT = 1
MANIFEST_KIND = "enead-classifier-images"
IMAGE_VERSION = 2  # bump when rendering or corruption changes: a fresh cache folder is used
SCENARIO_IMAGES = "images.json"  # per scenario folder: its images and their sha256, written last


class ImageDataError(ValueError):
    """A manifest or image file that is missing, corrupt or malformed; the message names it."""


@dataclass
class ImageSetSettings:
    scenarios: ScenarioSetSettings = spec(ScenarioSetSettings(), help="the scenario dataset")
    images_per_scenario: int = spec(16, help="frames rendered per scenario", min=1, max=10000)
    tile_hw: list[int] = spec(
        [24, 32], help="height and width of each of the six camera tiles", unit="px"
    )
    workers: int = spec(2, help="processes rendering images (and generating clips)", min=0)

    def __post_init__(self) -> None:
        if len(self.tile_hw) != 2 or min(self.tile_hw) < 8:
            raise ValueError(f"tile_hw = {self.tile_hw}: expected [height, width], each >= 8")


@dataclass(frozen=True)
class ImageItem:
    path: Path
    level: int  # 1 = easiest .. k = hardest
    scenario: str


@dataclass
class ImageManifest:
    """A loaded manifest: the levels, the image size and every scenario with its images."""

    path: Path
    levels: int
    image_hw: tuple[int, int]
    scenarios: list[dict[str, Any]] = field(default_factory=list)

    def items(self, split: str) -> list[ImageItem]:
        folder = self.path.parent
        return [
            ImageItem(folder / image["file"], int(s["level"]), str(s["key"]))
            for s in self.scenarios
            if s["split"] == split
            for image in s["images"]
        ]

    def verify(self) -> None:
        """Every image the manifest lists is present and has its recorded sha256 (a user's
        manifest is checked before training, not trusted); ImageDataError names the first
        file that is not, and how many are not."""
        bad = []
        for scenario in self.scenarios:
            for image in scenario["images"]:
                path = self.path.parent / image["file"]
                if not path.is_file():
                    bad.append(f"{path} is missing")
                elif image.get("sha256") and _sha256(path) != image["sha256"]:
                    bad.append(f"{path} does not have the manifest's sha256 {image['sha256']}")
        if bad:
            raise ImageDataError(
                f"{self.path}: {len(bad)} image(s) do not match the manifest; first: {bad[0]}"
            )

    @classmethod
    def load(cls, path: str | Path) -> ImageManifest:
        path = Path(path)
        if not path.is_file():
            raise ImageDataError(f"image manifest {path} does not exist")
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as error:
            raise ImageDataError(f"image manifest {path} is not readable JSON: {error}") from None
        if data.get("kind") != MANIFEST_KIND or data.get("format_version") != MANIFEST_FORMAT:
            raise ImageDataError(
                f"{path}: not an EneAD image manifest of format {MANIFEST_FORMAT} "
                f"(kind {data.get('kind')!r}, format {data.get('format_version')!r})"
            )
        levels, image_hw = data.get("levels"), data.get("image_hw")
        if not isinstance(levels, int) or levels < 2:
            raise ImageDataError(f"{path}: levels = {levels!r}, expected an integer >= 2")
        if not (isinstance(image_hw, list) and len(image_hw) == 2):
            raise ImageDataError(f"{path}: image_hw = {image_hw!r}, expected [height, width]")
        for number, scenario in enumerate(data.get("scenarios", [])):
            where = f"{path}: scenarios[{number}]"
            missing = {"key", "split", "level", "images"} - set(scenario)
            if missing:
                raise ImageDataError(f"{where} lacks {sorted(missing)}")
            if scenario["split"] not in ("train", "test"):
                raise ImageDataError(f"{where}: split {scenario['split']!r}; allowed train, test")
            level = scenario["level"]
            if isinstance(level, bool) or not isinstance(level, int) or not 1 <= level <= levels:
                raise ImageDataError(f"{where}: level {level!r} is outside 1..{levels}")
        return cls(path, levels, (int(image_hw[0]), int(image_hw[1])), data.get("scenarios", []))


def read_image(path: Path, image_hw: tuple[int, int]) -> np.ndarray:
    """The (H, W, 3) uint8 RGB image at ``path``; a missing, corrupt or wrongly sized file
    raises ImageDataError naming it."""
    import cv2

    if not path.is_file():
        raise ImageDataError(f"image file {path} is missing")
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise ImageDataError(f"image file {path} is corrupt or not an image")
    if image.shape[:2] != tuple(image_hw):
        raise ImageDataError(
            f"image file {path} is {image.shape[1]}x{image.shape[0]} px; the manifest says "
            f"{image_hw[1]}x{image_hw[0]}"
        )
    return image[..., ::-1].copy()  # BGR -> RGB


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def frames_of(frames: int, count: int) -> list[int]:
    """``count`` frames spread evenly over a clip (the middle of equal parts)."""
    count = min(count, frames)
    return sorted({int((i + 0.5) * frames / count) for i in range(count)})


def _render_scenario(
    record: ScenarioRecord,
    lane_width_m: float,
    tile_hw: tuple[int, int],
    images: int,
    seed: int,
    folder: str,
) -> list[dict[str, Any]]:
    """Render, corrupt and write one scenario's images (runs in a worker process)."""
    import cv2

    from enead.classifier.corruption import corrupt
    from enead.classifier.render import RoadGeometry, SurroundRenderer

    clip = record.load()
    renderer = SurroundRenderer(RoadGeometry(record.spec.lanes, lane_width_m), tile_hw)
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    entries = []
    for frame in frames_of(clip.frames, images):
        clean = renderer.render(clip, frame)
        image_seed = int(
            stream_seed(seed, "classifier-image", record.sha256, frame).generate_state(1)[0]
        )
        image = corrupt(clean, record.spec.condition, record.spec.severity, image_seed)
        target = out / f"{frame:05d}.png"
        with atomic_target(target) as tmp:
            if not cv2.imwrite(str(tmp), image[..., ::-1]):
                raise OSError(f"could not write {tmp}")
        entries.append({"frame": frame, "file": target.name, "sha256": _sha256(target)})
    # written last: a stage interrupted after this scenario reuses its images (verified)
    write_json_atomic(out / SCENARIO_IMAGES, {"images": entries})
    return entries


def _finished_scenario(folder: Path, key: str) -> dict[str, Any] | None:
    """A scenario's images as an interrupted build left them (its SCENARIO_IMAGES record),
    or None; the caller verifies their checksums before it reuses them."""
    record = folder / "images" / key / SCENARIO_IMAGES
    try:
        images = json.loads(record.read_text())["images"]
        for image in images:
            image["file"] = f"images/{key}/{image['file']}"
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return {"images": images}


def _valid_images(folder: Path, scenario: dict[str, Any]) -> bool:
    for image in scenario.get("images", []):
        path = folder / image["file"]
        if not path.is_file() or _sha256(path) != image.get("sha256"):
            log.warning("image %s is missing or changed: regenerating its scenario", path)
            return False
    return True


def _render_missing(todo, world: WorldConfig, settings: ImageSetSettings, tile_hw, seed, folder):
    """Render the scenarios ``todo`` (in ``settings.workers`` processes), with progress; per
    scenario, its image entries."""
    from enead.utils.progress import Progress

    arguments = [
        (
            r,
            world.road.lane_width_m,
            tile_hw,
            settings.images_per_scenario,
            seed,
            str(folder / "images" / r.path.stem),
        )
        for r in todo
    ]
    bar = Progress(len(todo), "rendering images", "scenarios", bar=bool(todo))
    if settings.workers <= 1 or len(todo) < 2:
        results = []
        for args in arguments:
            results.append(_render_scenario(*args))
            bar.advance()
    else:
        with ProcessPoolExecutor(settings.workers, mp_context=get_context("spawn")) as pool:
            futures = [pool.submit(_render_scenario, *args) for args in arguments]
            results = []
            for future in futures:
                results.append(future.result())
                bar.advance()
    bar.close()
    return results


def build_image_dataset(
    world: WorldConfig,
    energy: VehicleEnergyParams,
    zoo: PerceptionConfig,
    settings: ImageSetSettings,
    level_settings: LevelSettings,
    seed: int,
    cache_dir: str | Path,
) -> tuple[ImageManifest, dict[str, Any]]:
    """Build (or verify and reuse) the images, labelled by the run's levels artefact
    (``level_settings.file``, or cut from this dataset: enead.perception.levels.levels_for);
    returns the manifest and statistics. The images do not depend on the levels: new levels
    rewrite the manifest and reuse every image."""
    cache_dir = Path(cache_dir)
    dataset, _ = build_dataset(
        world, settings.scenarios, seed, energy, cache_dir, workers=settings.workers
    )
    records = list(dataset)
    levels = levels_for(
        records, zoo, level_settings, seed, world.step_s, cache_dir, "the classifier's images"
    )
    folder = cache_dir / "classifier_images" / _images_key(records, settings, seed)
    manifest_path = folder / "manifest.json"
    previous = _previous_entries(manifest_path)
    tile_hw = (int(settings.tile_hw[0]), int(settings.tile_hw[1]))
    scenarios, todo = {}, []
    for record, entry in zip(records, _entries(records, levels, world.step_s), strict=True):
        old = previous.get(entry["key"]) or _finished_scenario(folder, entry["key"])
        if old is not None and _valid_images(folder, old):
            entry["images"] = old["images"]
        else:
            todo.append(record)
        scenarios[entry["key"]] = entry
    results = _render_missing(todo, world, settings, tile_hw, seed, folder)
    for record, images in zip(todo, results, strict=True):
        for image in images:
            image["file"] = f"images/{record.path.stem}/{image['file']}"
        scenarios[record.path.stem]["images"] = images
    ordered = [scenarios[r.path.stem] for r in records]
    write_json_atomic(
        manifest_path,
        {
            "format_version": MANIFEST_FORMAT,
            "kind": MANIFEST_KIND,
            "levels": levels.count,
            "image_hw": [2 * tile_hw[0], 3 * tile_hw[1]],
            "labeller": levels.data["labeller"],
            "levels_file": str(levels.path),
            "emulated": True,  # images rendered from SUMO and labels from a detector emulator
            "scenarios": ordered,
        },
    )
    stats = {
        "scenarios": len(records),
        "rendered": len(todo),
        "reused": len(records) - len(todo),
        "images": sum(len(s["images"]) for s in ordered),
        "kind_fallbacks": sum(not levels.known(r.spec) for r in records),
        "levels": levels.summary(),
    }
    log.info(
        "image dataset: %d scenarios (%d reused, %d rendered) -> %s",
        len(records),
        stats["reused"],
        stats["rendered"],
        manifest_path,
    )
    return ImageManifest.load(manifest_path), stats


def _images_key(records, settings: ImageSetSettings, seed: int) -> str:
    """The images' cache key: the clips, the image settings (not the workers), the image
    format and the seed; the levels are not in it (new levels reuse every image)."""
    key_payload = {
        "scenarios": [r.sha256 for r in records],
        "settings": {k: v for k, v in asdict(settings).items() if k != "workers"},
        "image_version": IMAGE_VERSION,
        "seed": seed,
    }
    return hashlib.sha256(json.dumps(key_payload, sort_keys=True).encode()).hexdigest()[:16]


def _previous_entries(manifest_path: Path) -> dict[str, dict[str, Any]]:
    """The scenarios of an earlier manifest in the same folder, by key (none if unreadable)."""
    if not manifest_path.is_file():
        return {}
    try:
        return {s["key"]: s for s in ImageManifest.load(manifest_path).scenarios}
    except ImageDataError as error:
        log.warning("%s; rebuilding it", error)
        return {}


def _entries(records, levels, step_s: float) -> list[dict[str, Any]]:
    """Each scenario's manifest entry without its images: spec, expected NDS, duration,
    distance driven and level."""
    expected = {s["key"]: s["nds_expected"] for s in levels.data.get("scenarios", [])}
    entries = []
    for record in records:
        spec = record.spec
        entries.append(
            {
                "key": record.path.stem,
                "index": spec.index,
                "split": spec.split,
                "condition": spec.condition,
                "severity": spec.severity,
                "density_veh_per_km_lane": spec.density_veh_per_km_lane,
                "lanes": spec.lanes,
                "vehicle_nds_expected": expected.get(record.path.stem),
                "duration_s": record.frames * step_s,
                "distance_km": float(np.sum(record.load().ego_speed_mps) * step_s) / 1000.0,
                "level": levels.level_of(spec),
            }
        )
    return entries
