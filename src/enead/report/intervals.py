"""Claims as comparisons with intervals: paired bootstrap over routes, and a three-way verdict.

A framework's figure pools its episodes (enead.decision.metrics.summarise: steps, distance
and energy summed over the episodes, then divided). Two frameworks driven on the same
routes (same band, route index and seed) are compared pair by pair: a bootstrap resample
draws route pairs with replacement, pools each framework's episodes of the drawn pairs and
computes the comparison (a ratio, a change in percent or a difference). The 95 % interval
is scipy.stats.bootstrap's (BCa, seeded, so a report is reproducible) over those resamples.

A claim "statistic >= bound" is **met** when the whole interval lies at or above the bound,
**not met** when it lies below, and **not distinguishable** when it straddles the bound (and
mirrored for "<="). A per-band claim is met when every band meets it, not met when any band
does not, else not distinguishable.
"""

from __future__ import annotations

import math
import warnings
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy import stats

CONFIDENCE = 0.95
RESAMPLES = 4999
SEED = 0
MET, NOT_MET, UNDECIDED = "met", "not met", "not distinguishable"

# metric -> (numerator, denominator) per episode: pooled = sum(numerator) / sum(denominator)
POOLED = {
    "ttc_r": (lambda e: 100.0 * e["unsafe_steps"], lambda e: e["steps"]),
    "vel": (lambda e: e["speed_sum"], lambda e: e["steps"]),
    "ac": (lambda e: e["abs_jerk_sum"], lambda e: e["steps"]),
    "dec": (lambda e: e["dec_sum"], lambda e: e["dec_steps"]),
    # kWh/100 km per episode times its distance: the episode's energy (up to a constant)
    "ene_p": (lambda e: e["ene_p"] * e["distance_km"], lambda e: e["distance_km"]),
    "ene_d": (lambda e: e["ene_d"] * e["distance_km"], lambda e: e["distance_km"]),
    "ene_d_steady": (lambda e: e["ene_d_steady"] * e["distance_km"], lambda e: e["distance_km"]),
    "collision_share": (lambda e: float(e["collided"]), lambda e: 1.0),
    "return": (lambda e: e["return"], lambda e: 1.0),  # decision_gym's episodes: mean return
}


def pair_routes(
    a: list[dict[str, Any]], b: list[dict[str, Any]]
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The episodes of ``a`` and ``b`` that share a route (band, route, seed; repeats in
    order), as two aligned lists in ``a``'s order; episodes without a partner are left out."""

    def keyed(episodes):
        seen: dict[tuple, int] = defaultdict(int)
        out = {}
        for e in episodes:
            key = (e.get("band"), e.get("route"), e.get("seed"))
            out[key + (seen[key],)] = e
            seen[key] += 1
        return out

    left, right = keyed(a), keyed(b)
    common = [key for key in left if key in right]
    return [left[k] for k in common], [right[k] for k in common]


def _columns(episodes: list[dict[str, Any]], metric: str) -> tuple[np.ndarray, np.ndarray]:
    numerator, denominator = POOLED[metric]
    return (
        np.array([numerator(e) for e in episodes], dtype=float),
        np.array([denominator(e) for e in episodes], dtype=float),
    )


def _pooled(columns: tuple[np.ndarray, np.ndarray], index: np.ndarray, metric: str) -> np.ndarray:
    """The pooled metric of the episodes ``index`` (..., n) selects."""
    numerator, denominator = (np.take(c, index).sum(axis=-1) for c in columns)
    with np.errstate(invalid="ignore", divide="ignore"):
        value = numerator / denominator
    if metric == "dec":  # no deceleration window at all: 0, as summarise() reads it
        value = np.where(denominator > 0, value, 0.0)
    return value


def pooled(episodes: list[dict[str, Any]], metric: str) -> float:
    """One framework's pooled ``metric`` (also ``dr_steady``: DR on the corrected Ene-D)."""
    return float(_metric(_all_columns(episodes, metric), np.arange(len(episodes)), metric))


def _all_columns(episodes, metric):
    names = ("ene_p", "ene_d_steady") if metric == "dr_steady" else (metric,)
    return {name: _columns(episodes, name) for name in names}


def _metric(columns: dict, index: np.ndarray, metric: str) -> np.ndarray:
    if metric == "dr_steady":  # km per kWh of perception plus steady driving energy
        total = _pooled(columns["ene_p"], index, "ene_p")
        total = total + _pooled(columns["ene_d_steady"], index, "ene_d_steady")
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(total > 0, 100.0 / total, np.nan)
    return _pooled(columns[metric], index, metric)


COMPARISONS = {
    "ratio": lambda a, b: a / b,  # a over b
    "pct_change": lambda a, b: 100.0 * (a / b - 1.0),  # a against b, in percent
    "difference": lambda a, b: a - b,
}


def compare(
    a: list[dict[str, Any]],
    b: list[dict[str, Any]],
    metric: str,
    comparison: str,
    *,
    seed: int = SEED,
    resamples: int = RESAMPLES,
) -> dict[str, Any]:
    """``comparison`` of a's pooled ``metric`` against b's on their shared routes, with its
    paired 95 % bootstrap interval: {"estimate", "ci95", "pairs"}."""
    a, b = pair_routes(a, b)
    n = len(a)
    if n == 0:
        return {"estimate": None, "ci95": [None, None], "pairs": 0}
    statistic = _paired_statistic(a, b, metric, comparison)
    estimate = float(statistic(np.arange(n)))
    low = high = None  # one pair (or an undefined estimate) has no interval
    if n > 1 and math.isfinite(estimate):
        with warnings.catch_warnings():  # a degenerate BCa falls back to percentiles below
            warnings.simplefilter("ignore", RuntimeWarning)
            warnings.simplefilter("ignore", stats.DegenerateDataWarning)
            result = stats.bootstrap(
                (np.arange(n),),
                statistic,
                vectorized=True,
                n_resamples=resamples,
                confidence_level=CONFIDENCE,
                method="BCa",
                random_state=np.random.default_rng(seed),
            )
        low, high = (float(v) for v in result.confidence_interval)
        if not (math.isfinite(low) and math.isfinite(high)):  # BCa degenerate: percentile
            finite = result.bootstrap_distribution[np.isfinite(result.bootstrap_distribution)]
            tail = 100.0 * (1.0 - CONFIDENCE) / 2.0
            low, high = (float(v) for v in np.percentile(finite, [tail, 100.0 - tail]))
    return {"estimate": estimate, "ci95": [low, high], "pairs": n}


def _paired_statistic(a, b, metric: str, comparison: str):
    """statistic(index, axis=-1): the comparison on the aligned pairs ``index`` selects."""
    columns_a, columns_b = _all_columns(a, metric), _all_columns(b, metric)
    combine = COMPARISONS[comparison]

    def statistic(index, axis=-1):
        index = np.moveaxis(np.asarray(index), axis, -1)
        with np.errstate(invalid="ignore", divide="ignore"):
            return combine(_metric(columns_a, index, metric), _metric(columns_b, index, metric))

    return statistic


def compare_over_clusters(
    a: list[dict[str, Any]],
    b: list[dict[str, Any]],
    metric: str,
    comparison: str,
    cluster: Callable[[dict[str, Any]], Any],
    *,
    seed: int = SEED,
    resamples: int = RESAMPLES,
) -> dict[str, Any]:
    """As :func:`compare`, with a two-level bootstrap: draw clusters of pairs (the training
    seeds) with replacement, then pairs within each drawn cluster, so the interval (95 %
    percentile) covers the spread between clusters as well as within them: a verdict on a
    recipe, not on its trained networks. {"estimate", "ci95", "pairs", "clusters"}; no
    interval with fewer than 2 clusters (with 2, only three cluster draws exist: crude)."""
    a, b = pair_routes(a, b)
    labels = [cluster(e) for e in a]
    groups = [np.flatnonzero([x == label for x in labels]) for label in dict.fromkeys(labels)]
    out = {"estimate": None, "ci95": [None, None], "pairs": len(a), "clusters": len(groups)}
    if not a:
        return out
    statistic = _paired_statistic(a, b, metric, comparison)
    out["estimate"] = float(statistic(np.arange(len(a))))
    if len(groups) < 2:
        return out
    rng = np.random.default_rng(seed)
    values = np.empty(resamples)
    for r in range(resamples):
        drawn = (groups[k] for k in rng.integers(len(groups), size=len(groups)))
        values[r] = statistic(np.concatenate([g[rng.integers(len(g), size=len(g))] for g in drawn]))
    finite = values[np.isfinite(values)]
    tail = 100.0 * (1.0 - CONFIDENCE) / 2.0
    out["ci95"] = [float(v) for v in np.percentile(finite, [tail, 100.0 - tail])]
    return out


def verdict(ci95: list[float | None], bound: float, direction: str) -> str | None:
    """met / not met / not distinguishable for "statistic ``direction`` bound" (">=" or
    "<="), from the interval; None without one."""
    low, high = ci95
    if low is None or high is None or math.isnan(low) or math.isnan(high):
        return None
    if direction == ">=":
        return MET if low >= bound else NOT_MET if high < bound else UNDECIDED
    if direction == "<=":
        return MET if high <= bound else NOT_MET if low > bound else UNDECIDED
    raise ValueError(f"direction {direction!r}: allowed '>=', '<='")


def combined(verdicts: list[str | None]) -> str | None:
    """A per-band claim's verdict: met only if every band meets it."""
    if not verdicts or None in verdicts:
        return None
    if NOT_MET in verdicts:
        return NOT_MET
    return MET if all(v == MET for v in verdicts) else UNDECIDED


def claim(
    a: list[dict[str, Any]],
    b: list[dict[str, Any]],
    metric: str,
    comparison: str,
    bound: float,
    direction: str,
) -> dict[str, Any]:
    """One comparison with its interval and verdict against ``bound``."""
    result = compare(a, b, metric, comparison)
    return {
        **result,
        "metric": metric,
        "comparison": comparison,
        "bound": bound,
        "direction": direction,
        "verdict": verdict(result["ci95"], bound, direction),
    }


def share_interval(count: int, total: int) -> list[float | None]:
    """Clopper-Pearson 95 % interval of a share (collisions per route)."""
    if total == 0:
        return [None, None]
    interval = stats.binomtest(count, total).proportion_ci(CONFIDENCE, method="exact")
    return [float(interval.low), float(interval.high)]
