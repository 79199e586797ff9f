"""Perception difficulty of scenarios: the unified detector's NDS, cut into k levels.

The paper labels scenarios by the NDS a unified detector (SparseBEV) reaches on them and cuts
the sorted scenarios into k equal groups; level 1 is the easiest. The classifier learns to
predict these levels from images and the tuner tunes one instance per level, so both read
them from here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from enead.perception.zoo import PerceptionConfig
from enead.world.dataset import ScenarioRecord


def scenario_nds(
    records: list[ScenarioRecord],
    zoo: PerceptionConfig,
    labeller: str,
    cache_dir: Path,
    seed: int,
    step_s: float,
) -> list[dict[str, float]]:
    """The labeller's vehicle NDS of each scenario (all its 20 Hz frames), with the clip's
    duration and distance driven. NDS is None for a clip with no vehicle within range: it
    has nothing to detect, so no difficulty to measure."""
    from enead.perception.configuration import DetectionCache
    from enead.perception.emulator import ground_truth
    from enead.perception.nds import vehicle_metrics

    model = zoo.model(labeller)
    cache = DetectionCache(cache_dir, seed)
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
