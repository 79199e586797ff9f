"""Perception difficulty of scenarios: the unified detector's NDS on each scenario.

The paper labels scenarios by the NDS a unified detector (SparseBEV) reaches on them and cuts
the sorted scenarios into k equal groups (:func:`assign_levels`, the paper's rule, kept for
comparison); level 1 is the easiest. EneAD's levels are defined and cut once in
enead.perception.levels, from these scores; every stage reads that artefact.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from enead.perception.zoo import PerceptionConfig
from enead.world.dataset import ScenarioRecord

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


def labeller_fingerprint(zoo: PerceptionConfig, labeller: str) -> list[str]:
    """What the labels depend on in the zoo: the labeller's name and emulator parameters (and
    its branches' for a gated model): cached labels are reused only while these hold."""
    from enead.perception.configuration import emulator_hash

    model = zoo.model(labeller)
    branches = sorted(set(model.branches.values()))
    return [model.name, emulator_hash(model)] + [emulator_hash(zoo.model(b)) for b in branches]
