"""The scenario dataset: clips generated in worker processes, cached, verified on every load.

Layout under ``<cache_dir>/scenarios/<world fingerprint>/``:

- ``<scenario key>.npz``: one clip (enead.world.clip, format version 1), written atomically;
- ``<scenario key>.json``: its record (spec, counts, sha256 of the npz), written after it;
- ``datasets/<dataset key>.json``: the manifest of one dataset (format version, world and
  settings, every scenario with its split and file), written last, atomically.

A clip is reused only when its record exists and the npz's sha256 matches it, so a file left
partial or corrupt by an interrupted run is detected and rebuilt, never loaded. The world
fingerprint hashes the world and energy config, the clip format and SUMO's version: change
any of them and a fresh folder is used.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass
from functools import partial
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from enead.config.schemas import VehicleEnergyParams
from enead.utils.run import write_json_atomic
from enead.world.clip import FORMAT_VERSION, Clip, ClipFormatError
from enead.world.config import WorldConfig
from enead.world.network import sumo_version
from enead.world.scenario import ScenarioSetSettings, ScenarioSpec, draw_scenarios

log = logging.getLogger(__name__)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def world_fingerprint(world: WorldConfig, energy: VehicleEnergyParams) -> str:
    payload = json.dumps(
        {
            "world": asdict(world),
            "energy": asdict(energy),
            "format": FORMAT_VERSION,
            "sumo": sumo_version(),
        },
        sort_keys=True,
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class ScenarioRecord:
    """A scenario of a dataset and where its clip lies."""

    spec: ScenarioSpec
    path: Path
    frames: int
    boxes: int
    sha256: str
    density_mean: float
    density_std: float
    generation_s: float

    def load(self) -> Clip:
        return Clip.load(self.path)

    @classmethod
    def of(cls, spec: ScenarioSpec, path: Path, record: dict[str, Any]) -> ScenarioRecord:
        """From a clip's JSON record."""
        return cls(
            spec=spec,
            path=path,
            frames=record["frames"],
            boxes=record["boxes"],
            sha256=record["sha256"],
            density_mean=record["density_mean"],
            density_std=record["density_std"],
            generation_s=record["generation_s"],
        )


@dataclass(frozen=True)
class ScenarioDataset:
    manifest_path: Path
    scenarios: tuple[ScenarioRecord, ...]

    def split(self, name: str) -> list[ScenarioRecord]:
        return [s for s in self.scenarios if s.spec.split == name]

    def __iter__(self) -> Iterator[ScenarioRecord]:
        return iter(self.scenarios)

    def __len__(self) -> int:
        return len(self.scenarios)


def _record_path(folder: Path, key: str) -> Path:
    return folder / f"{key}.json"


def _valid_record(folder: Path, key: str) -> dict[str, Any] | None:
    """The clip's record when the clip is complete and unchanged; None otherwise."""
    record_file, clip_file = _record_path(folder, key), folder / f"{key}.npz"
    if not (record_file.is_file() and clip_file.is_file()):
        return None
    try:
        record = json.loads(record_file.read_text())
    except (json.JSONDecodeError, OSError):
        return None
    if record.get("format_version") != FORMAT_VERSION or record.get("sha256") != _sha256(clip_file):
        return None
    return record


def generate_one(
    world: WorldConfig,
    energy: VehicleEnergyParams,
    spec: ScenarioSpec,
    cache_dir: str,
    folder: str,
    key: str,
) -> dict[str, Any]:
    """Simulate and store one clip (runs in a worker process: libsumo is per process)."""
    from enead.world.clip import record as record_clip
    from enead.world.sim import HighwaySimulation

    start = time.perf_counter()
    with HighwaySimulation(world, spec, energy, cache_dir) as sim:
        setup_s = time.perf_counter() - start
        clip = record_clip(sim, spec.duration_s)
    elapsed = time.perf_counter() - start
    clip_file = Path(folder) / f"{key}.npz"
    clip.save(clip_file)
    density = clip.density_measured
    record = {
        "format_version": FORMAT_VERSION,
        "spec": asdict(spec),
        "frames": clip.frames,
        "boxes": clip.boxes,
        "sha256": _sha256(clip_file),
        "density_mean": float(density.mean()) if len(density) else float("nan"),
        "density_std": float(density.std()) if len(density) else float("nan"),
        "generation_s": elapsed,
        "setup_s": setup_s,
        "worker_pid": os.getpid(),
    }
    write_json_atomic(_record_path(Path(folder), key), record)
    return record


def build_dataset(
    world: WorldConfig,
    settings: ScenarioSetSettings,
    seed: int,
    energy: VehicleEnergyParams,
    cache_dir: str | Path,
    *,
    workers: int = 2,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[ScenarioDataset, dict[str, Any]]:
    """Generate the missing clips of the dataset (in ``workers`` processes) and load it.

    Returns the dataset and generation statistics (reused and generated clip counts).
    ``workers = 0`` generates in this process (for debugging: a SUMO crash then takes the
    process down).
    """
    cache_dir = Path(cache_dir)
    fingerprint = world_fingerprint(world, energy)
    folder = cache_dir / "scenarios" / fingerprint
    folder.mkdir(parents=True, exist_ok=True)
    specs = draw_scenarios(world, settings, seed)
    keys = [spec.key(fingerprint) for spec in specs]
    records: dict[str, dict[str, Any]] = {}
    todo = []
    for spec, key in zip(specs, keys, strict=True):
        record = _valid_record(folder, key)
        if record is None:
            todo.append((spec, key))
        else:
            records[key] = record
    reused = len(records)
    generate = partial(generate_one, world, energy, cache_dir=str(cache_dir), folder=str(folder))
    if progress:
        progress(0, len(todo))
    if todo and workers == 0:
        for done, (spec, key) in enumerate(todo, 1):
            records[key] = generate(spec=spec, key=key)
            if progress:
                progress(done, len(todo))
    elif todo:
        records.update(_generate_in_processes(generate, todo, workers, progress))
    scenarios = [
        ScenarioRecord.of(spec, folder / f"{key}.npz", records[key])
        for spec, key in zip(specs, keys, strict=True)
    ]
    manifest_path = _write_manifest(
        folder, fingerprint, seed, settings, world, specs, keys, records
    )
    stats = {
        "reused": reused,
        "generated": len(todo),
        "generated_records": [records[key] for _, key in todo],
    }
    return ScenarioDataset(manifest_path, tuple(scenarios)), stats


def _generate_in_processes(generate, todo, workers: int, progress) -> dict[str, dict[str, Any]]:
    """The missing clips generated in ``workers`` spawned processes (libsumo holds one
    simulation per process); a failure cancels the rest and names the scenario."""
    records, done = {}, 0
    context = get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = {pool.submit(generate, spec=spec, key=key): (spec, key) for spec, key in todo}
        try:
            for future in as_completed(futures):
                spec, key = futures[future]
                try:
                    records[key] = future.result()
                except BrokenProcessPool:
                    raise RuntimeError(
                        f"a SUMO worker process died while generating scenario "
                        f"{spec.index} (seed {spec.seed}); nothing of it was kept"
                    ) from None
                except Exception as error:
                    raise RuntimeError(
                        f"scenario {spec.index} (seed {spec.seed}) failed: {error}"
                    ) from error
                done += 1
                if progress:
                    progress(done, len(todo))
        except BaseException:
            for future in futures:
                future.cancel()
            raise
    return records


def _write_manifest(folder, fingerprint, seed, settings, world, specs, keys, records) -> Path:
    """The dataset's manifest (every clip's key, file, sha256 and spec), named by its seed,
    settings and keys."""
    manifest = {
        "format_version": FORMAT_VERSION,
        "world_fingerprint": fingerprint,
        "sumo": sumo_version(),
        "seed": seed,
        "settings": asdict(settings),
        "world": asdict(world),
        "scenarios": [
            {"key": key, "file": f"{key}.npz", "sha256": records[key]["sha256"], **asdict(spec)}
            for spec, key in zip(specs, keys, strict=True)
        ],
    }
    dataset_key = hashlib.sha256(
        json.dumps({"seed": seed, "settings": asdict(settings), "keys": keys}).encode()
    ).hexdigest()[:16]
    manifest_path = folder / "datasets" / f"{dataset_key}.json"
    write_json_atomic(manifest_path, manifest)
    return manifest_path


def load_manifest(path: str | Path) -> ScenarioDataset:
    """A dataset from its manifest, every clip verified against its recorded sha256."""
    path = Path(path)
    try:
        manifest = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise ClipFormatError(f"{path}: not a readable dataset manifest ({error})") from None
    if manifest.get("format_version") != FORMAT_VERSION:
        raise ClipFormatError(
            f"{path}: manifest format {manifest.get('format_version')}, expected {FORMAT_VERSION}"
        )
    folder = path.parent.parent
    scenarios = []
    for entry in manifest["scenarios"]:
        record = _valid_record(folder, entry["key"])
        if record is None or record["sha256"] != entry["sha256"]:
            raise ClipFormatError(
                f"{folder / entry['file']}: missing, partial or changed since "
                "the manifest was written; rebuild the dataset"
            )
        spec = ScenarioSpec(**{k: entry[k] for k in ScenarioSpec.__dataclass_fields__})
        scenarios.append(ScenarioRecord.of(spec, folder / entry["file"], record))
    return ScenarioDataset(path, tuple(scenarios))
