"""Perception difficulty of scenarios: the unified detector's NDS, cut into k levels.

The paper labels scenarios by the NDS a unified detector (SparseBEV) reaches on them and cuts
the sorted scenarios into k equal groups; level 1 is the easiest. The classifier learns to
predict these levels from images and the tuner tunes one instance per level, so both read
them from here.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from enead.config.schemas import VehicleEnergyParams
from enead.perception.zoo import PerceptionConfig
from enead.world.config import WorldConfig
from enead.world.dataset import ScenarioRecord
from enead.world.scenario import ScenarioSpec

log = logging.getLogger(__name__)


def scenario_nds(
    records: list[ScenarioRecord],
    zoo: PerceptionConfig,
    labeller: str,
    cache_dir: Path | None,
    seed: int,
    step_s: float,
) -> list[dict[str, float]]:
    """The labeller's vehicle NDS of each scenario (all its 20 Hz frames), with the clip's
    duration and distance driven. NDS is None for a clip with no vehicle within range: it
    has nothing to detect, so no difficulty to measure. ``cache_dir`` None keeps the
    detections in memory only."""
    from enead.perception.configuration import DetectionCache
    from enead.perception.emulator import ground_truth
    from enead.perception.nds import vehicle_metrics

    model = zoo.model(labeller)
    cache = DetectionCache(cache_dir, seed, memory_items=0 if cache_dir is None else 512)
    scores = []
    for record in records:
        branch = zoo.model(model.branches[record.spec.condition]) if model.branches else model
        clip = record.load()
        detections = cache.get(branch, record, clip)
        gt = ground_truth(clip)
        scores.append(
            {
                "vehicle_nds": (
                    vehicle_metrics(gt, detections, clip.frames).nds if len(gt.in_range()) else None
                ),
                "duration_s": clip.frames * step_s,
                "distance_km": float(np.sum(clip.ego_speed_mps) * step_s) / 1000.0,
            }
        )
    return scores


def assign_levels(nds: list[float], levels: int) -> list[int]:
    """Level per scenario: sorted by NDS (best first, ties by position), cut into ``levels``
    equal groups (sizes differ by at most one); 1 = easiest."""
    if len(nds) < levels:
        raise ValueError(f"{len(nds)} scenarios cannot fill {levels} difficulty levels")
    order = sorted(range(len(nds)), key=lambda i: (-nds[i], i))
    result = [0] * len(nds)
    for level, group in enumerate(np.array_split(np.array(order), levels), start=1):
        for index in group:
            result[int(index)] = level
    return result


def level_reliability(labels: list[int], reruns: list[list[int]], levels: int) -> dict:
    """How reproducible levels are, from the labels and the levels of independent reruns of
    the labeller on the same scenes (one list per rerun, aligned with ``labels``).

    - ``retest_agreement``: the mean share of scenarios whose rerun level equals the label.
    - ``ceiling_accuracy``: the share of scenarios whose label equals the most frequent rerun
      level (ties: the lower level). A predictor that knows every scene exactly, but not the
      emulator's random draw behind one label, can do no better than the most probable level;
      the reruns estimate it independently of the label, so this estimates the highest
      accuracy any image classifier can reach on these labels (slightly low for few reruns).
    """
    if not reruns:
        raise ValueError("level_reliability needs at least one rerun")
    label = np.asarray(labels)
    runs = np.asarray(reruns)
    if runs.shape[1:] != label.shape:
        raise ValueError(f"reruns have shape {runs.shape}; expected (reruns, {label.size})")
    counts = np.stack([(runs == level).sum(axis=0) for level in range(1, levels + 1)])
    modal = 1 + counts.argmax(axis=0)  # argmax takes the first maximum: the lower level
    return {
        "reruns": int(runs.shape[0]),
        "retest_agreement": float((runs == label).mean()),
        "ceiling_accuracy": float((modal == label).mean()),
    }


def rerun_levels(
    records: list[ScenarioRecord],
    zoo: PerceptionConfig,
    labeller: str,
    levels: int,
    seed: int,
    step_s: float,
    reruns: int,
    cache_dir: str | Path,
) -> list[list[int | None]]:
    """The levels of ``reruns`` independent reruns of the labeller on the same scenarios
    (emulator seeds drawn from ``seed``'s "label-rerun" stream, never ``seed`` itself), each
    cut by its own NDS ranking as the labels are. Cached under ``<cache_dir>/difficulty/``;
    the detections stay in memory (a rerun is about 3 s for 160 scenarios)."""
    from enead.utils.run import stream_seed

    payload = {**_labels_key("reruns_of", records, zoo, labeller, levels, seed), "reruns": reruns}

    def compute() -> list[list[int | None]]:
        result = []
        for rerun in range(reruns):
            rerun_seed = int(stream_seed(seed, "label-rerun", rerun).generate_state(1)[0])
            scores = scenario_nds(records, zoo, labeller, None, rerun_seed, step_s)
            result.append(_cut([s["vehicle_nds"] for s in scores], levels))
        return result

    return _cached_levels("reruns-", payload, cache_dir, compute)


def labeller_fingerprint(zoo: PerceptionConfig, labeller: str) -> list[str]:
    """What the labels depend on in the zoo: the labeller's name and emulator parameters (and
    its branches' for a gated model): cached labels are reused only while these hold."""
    from enead.perception.configuration import emulator_hash

    model = zoo.model(labeller)
    branches = sorted(set(model.branches.values()))
    return [model.name, emulator_hash(model)] + [emulator_hash(zoo.model(b)) for b in branches]


def scenario_levels(
    records: list[ScenarioRecord],
    zoo: PerceptionConfig,
    labeller: str,
    levels: int,
    cache_dir: str | Path,
    seed: int,
    step_s: float,
) -> list[int | None]:
    """Level per scenario (None: no vehicle in range), cached as JSON under
    ``<cache_dir>/difficulty/``: every tuning job of a sweep reads the same levels."""

    payload = _labels_key("scenarios", records, zoo, labeller, levels, seed)

    def compute() -> list[int | None]:
        scores = scenario_nds(records, zoo, labeller, Path(cache_dir), seed, step_s)
        return _cut([s["vehicle_nds"] for s in scores], levels)

    return _cached_levels("", payload, cache_dir, compute)


def dataset_cut_points(
    records: list[ScenarioRecord],
    zoo: PerceptionConfig,
    labeller: str,
    levels: int,
    cache_dir: str | Path,
    seed: int,
    step_s: float,
) -> list[float]:
    """The labeller's NDS boundaries between the levels of a scenario dataset (k - 1 values,
    descending): NDS >= cuts[0] is level 1, below cuts[-1] level k. Each boundary lies midway
    between the groups it separates, so the dataset's own scenarios get exactly the levels
    :func:`scenario_levels` gives them (the classifier's labels and the tuner's instances).
    Cached under ``<cache_dir>/difficulty/``."""
    payload = _labels_key("cut_points_of", records, zoo, labeller, levels, seed)

    def compute() -> list[float]:
        scores = scenario_nds(records, zoo, labeller, Path(cache_dir), seed, step_s)
        ranked = sorted(
            (s["vehicle_nds"] for s in scores if s["vehicle_nds"] is not None), reverse=True
        )
        if len(ranked) < levels:
            raise ValueError(f"{len(ranked)} scenarios cannot fill {levels} difficulty levels")
        groups = np.array_split(np.array(ranked), levels)
        return [float(a[-1] + b[0]) / 2.0 for a, b in zip(groups, groups[1:], strict=False)]

    return _cached_levels("cuts-", payload, cache_dir, compute)


def level_of(nds: float | None, cut_points: list[float]) -> int:
    """The level of an NDS by descending cut points (None: nothing to detect, level 1)."""
    if nds is None:
        return 1
    return 1 + sum(nds < cut for cut in cut_points)


def route_levels(
    routes: list[ScenarioSpec],
    world: WorldConfig,
    energy: VehicleEnergyParams,
    zoo: PerceptionConfig,
    labeller: str,
    levels: int,
    cache_dir: str | Path,
    seed: int,
    cut_points: list[float] | None = None,
) -> list[int]:
    """Level per driving route.

    Each route is driven once by SUMO's own driver, as the scenario dataset's clips are, and
    the labeller's vehicle NDS on it gives its level: by ``cut_points`` (a scenario dataset's
    boundaries, :func:`dataset_cut_points`: the levels the classifier and the tuner know)
    or, without them, by the same rule over the route set (the ranked routes cut into
    ``levels`` equal groups). A route with no vehicle in range has nothing to detect: level 1.
    Cached under ``<cache_dir>/difficulty/`` (about 0.6-0.75 s per 40-s route to compute).
    """
    from dataclasses import asdict

    from enead.perception.emulator import emulate, ground_truth
    from enead.perception.nds import vehicle_metrics
    from enead.utils.run import stream_seed
    from enead.world.clip import record
    from enead.world.sim import HighwaySimulation

    payload = {
        "routes": [asdict(r) for r in routes],
        "world": asdict(world),
        "energy": asdict(energy),
        "labeller": labeller_fingerprint(zoo, labeller),
        "levels": levels,
        "seed": seed,
        **({"cut_points": cut_points} if cut_points is not None else {}),
    }

    def compute() -> list[int]:
        model = zoo.model(labeller)
        log.info("measuring the perception difficulty of %d routes (once; cached)", len(routes))
        nds: list[float | None] = []
        for route in routes:
            branch = zoo.model(model.branches[route.condition]) if model.branches else model
            with HighwaySimulation(world, route, energy, Path(cache_dir)) as sim:
                clip = record(sim, route.duration_s)
            rng = np.random.default_rng(stream_seed(seed, "difficulty", branch.name, route.seed))
            detections = emulate(clip, route.condition, route.severity, branch.emulator, rng)
            gt = ground_truth(clip)
            nds.append(
                vehicle_metrics(gt, detections, clip.frames).nds if len(gt.in_range()) else None
            )
        if cut_points is not None:
            return [level_of(value, cut_points) for value in nds]
        return [level or 1 for level in _cut(nds, levels)]

    return _cached_levels("routes-", payload, cache_dir, compute)


def _labels_key(
    name: str,
    records: list[ScenarioRecord],
    zoo: PerceptionConfig,
    labeller: str,
    levels: int,
    seed: int,
) -> dict:
    """What levels of a scenario set depend on (a cache key; ``name`` keeps the kinds apart)."""
    return {
        name: [r.sha256 for r in records],
        "labeller": labeller_fingerprint(zoo, labeller),
        "levels": levels,
        "seed": seed,
    }


def _cut(nds: list[float | None], levels: int) -> list[int | None]:
    """:func:`assign_levels` over the scenarios with an NDS; None for the others."""
    kept = [i for i, value in enumerate(nds) if value is not None]
    result: list[int | None] = [None] * len(nds)
    for i, level in zip(kept, assign_levels([nds[i] for i in kept], levels), strict=True):
        result[i] = level
    return result


def _cached_levels(prefix: str, payload: dict, cache_dir: str | Path, compute) -> list:
    """Levels stored as JSON under ``<cache_dir>/difficulty/``, keyed by what they depend on."""
    import hashlib
    import json

    from enead.utils.run import write_json_atomic

    key = hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()
    path = Path(cache_dir) / "difficulty" / f"{prefix}{key[:16]}.json"
    if path.is_file():
        try:
            return json.loads(path.read_text())["levels"]
        except (json.JSONDecodeError, KeyError, OSError):
            pass  # rebuilt below
    result = compute()
    write_json_atomic(path, {**payload, "levels": result})
    return result
