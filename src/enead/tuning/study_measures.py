"""What the tuning study measures on a tuning instance replayed against an exhaustive table.

``values`` is a level's table: one row per configuration of the knob space, (FP32-equivalent
FLOPs/s, vehicle NDS). The exhaustive dictionary is the one every configuration's evaluation
gives; a tuning method is judged by how many evaluations its dictionary needs to match it
(exactly, or within the draw noise) and by the normalised computation of its answers.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from enead.tuning.engine import Instance, dictionary_answers

OBJECTIVES = {"flops_per_s": "minimize", "vehicle_nds": "maximize"}

# The paper's figures are the paper's rule: an unmet requirement is answered by the
# highest-computation anchor, so an incumbent's normalised C-C never rises (the recorded
# study, docs/results/tuning_study, was made so). The sweeper's default is most_accurate.
FALLBACK = "highest_cost"


def anchors(values: np.ndarray) -> tuple[int, int]:
    """The table's cheapest and costliest configurations: the tuning's two anchors."""
    return int(np.argmin(values[:, 0])), int(np.argmax(values[:, 0]))


def normalised_cc(tuner: Instance, values: np.ndarray, thresholds: list[float], upto: int) -> float:
    """Mean over thresholds of the normalised cost of the dictionary's answer after ``upto``
    evaluations."""
    history = tuner.history
    tuner.history = history[:upto]
    try:
        answers = tuner.dictionary(thresholds, FALLBACK)
    finally:
        tuner.history = history
    low, high = values[tuner.anchors[0], 0], values[tuner.anchors[1], 0]
    return float(np.mean([(values[i, 0] - low) / (high - low) for i in answers.values()]))


def evaluations_until(
    tuner: Instance, thresholds: list[float], accept: Callable[[dict[float, int]], bool]
) -> int | None:
    """The first number of evaluations (anchors included) whose dictionary ``accept``s."""
    history = tuner.history
    try:
        for n in range(2, len(history) + 1):
            tuner.history = history[:n]
            if accept(tuner.dictionary(thresholds, FALLBACK)):
                return n
    finally:
        tuner.history = history
    return None


def evaluations_to_oracle(
    tuner: Instance, oracle: dict[float, int], thresholds: list[float]
) -> int | None:
    return evaluations_until(tuner, thresholds, lambda answers: answers == oracle)


def tolerant_costs(
    values: NDArray, thresholds: list[float], tolerance: float
) -> dict[float, float]:
    """Per requirement x, the cost of the cheapest configuration in the table that meets
    x + tolerance (the highest-computation configuration's when none does): a dictionary
    answer no costlier than that is as good as the exhaustive one within ``tolerance``."""
    highest = float(values[:, 0].max())
    costs = {}
    for x in thresholds:
        meeting = values[values[:, 1] >= x + tolerance, 0]
        costs[x] = float(meeting.min()) if len(meeting) else highest
    return costs


def evaluations_to_tolerance(
    tuner: Instance, values: NDArray, thresholds: list[float], tolerance: float
) -> int | None:
    """Evaluations until every answer of the dictionary costs no more than the exhaustive
    answer for the requirement raised by ``tolerance`` (tolerant_costs)."""
    bound = tolerant_costs(values, thresholds, tolerance)
    return evaluations_until(
        tuner,
        thresholds,
        lambda answers: all(values[answers[x], 0] <= bound[x] for x in thresholds),
    )


def draw_noise(tables: list[dict[str, Any]], thresholds: list[float]) -> dict[int, dict]:
    """How much of the table is the detector emulators' draw: per level, the standard
    deviation of each configuration's NDS over the tables (the same evaluation drawn with
    different seeds; median and max over the configurations), and the share of the
    exhaustive dictionary's answers (the first table's) that each other draw gives too; where
    the tables averaged several draws per evaluation, the first table's standard errors too
    (median and max)."""
    noise = {}
    for level in tables[0]["levels"]:
        stack = np.array([t["levels"][level] for t in tables])  # (draws, N, 2)
        spread = stack[:, :, 1].std(axis=0, ddof=1)
        answers = [exhaustive_answers(values, thresholds) for values in stack]
        kept = [np.mean([other[x] == answers[0][x] for x in thresholds]) for other in answers[1:]]
        noise[int(level)] = {
            "median_std": float(np.median(spread)),
            "max_std": float(spread.max()),
            "answers_kept": float(np.mean(kept)),
        }
        sems = tables[0].get("sems", {}).get(level)
        if sems:  # each evaluation's own standard error over the draws it averaged
            noise[int(level)].update(median_sem=float(np.median(sems)), max_sem=float(np.max(sems)))
    return noise


def curve_reach(curves: list[list[float]], target: float, share: float = 0.05) -> int | None:
    """The paper's reading of a tuning curve: the first evaluation count (curves start at 2)
    at which the mean over seeds of the normalised C-C is within ``share`` of ``target``."""
    mean = np.mean(curves, axis=0)
    within = np.flatnonzero(mean <= target * (1.0 + share) + 1e-12)
    return int(within[0]) + 2 if len(within) else None


def exhaustive_cc(values: NDArray, thresholds: list[float]) -> float:
    """The normalised C-C of the exhaustive dictionary (the curves' floor)."""
    low, high = values[anchors(values), 0]
    answers = exhaustive_answers(values, thresholds)
    return float(np.mean([(values[answers[x], 0] - low) / (high - low) for x in thresholds]))


def exhaustive_answers(values: NDArray, thresholds: list[float]) -> dict[float, int]:
    return dictionary_answers(
        [(i, {"flops_per_s": c, "vehicle_nds": q}) for i, (c, q) in enumerate(values)],
        OBJECTIVES,
        thresholds,
        anchors(values)[1],
        FALLBACK,
    )
