"""Cutting difficulty levels: expected NDS per scenario, kinds, levels, their retest.

The definition is in enead.perception.levels (which reads the artefact this builds); here
is how it is computed, once, by :func:`enead.perception.levels.levels_for`.
"""

from __future__ import annotations

import itertools
import math
import warnings
from typing import Any

import numpy as np

from enead.perception.levels import (
    ARTEFACT_KIND,
    CUT_RULES,
    FORMAT_VERSION,
    Levels,
    LevelSettings,
    kind_of,
)
from enead.utils.stats import mean_ci95


def cut_sorted(
    values: np.ndarray, weights: np.ndarray, levels: int, rule: str, min_share: float = 0.0
) -> list[int]:
    """Level (1..k) of each of ``values`` sorted best first (descending NDS), cut between
    entries only. ``gaps``: the boundaries in the NDS gaps between neighbours that are widest
    in sum, every level holding at least ``min_share`` of the weight. ``natural``: the least
    weighted within-level sum of squares (exact dynamic programme, Fisher's 1958 grouping).
    ``equal``: each boundary at the entry edge closest to the weighted j/k quantile (the
    paper's equal groups)."""
    n = len(values)
    if n < levels:
        raise ValueError(f"{n} kinds cannot fill {levels} difficulty levels")
    if rule == "gaps":
        cuts = _gap_cuts(np.asarray(values, float), np.asarray(weights, float), levels, min_share)
    elif rule == "equal":
        edges = np.concatenate([[0.0], np.cumsum(weights)])
        cuts, last = [], 0
        for j in range(1, levels):
            target = edges[-1] * j / levels
            lo, hi = last + 1, n - (levels - j)  # leave at least one entry per level
            cut = min(range(lo, hi + 1), key=lambda c: (abs(edges[c] - target), c))
            cuts.append(cut)
            last = cut
    elif rule == "natural":
        cuts = _fisher_cuts(np.asarray(values, float), np.asarray(weights, float), levels)
    else:
        raise ValueError(f"cut rule {rule!r}; allowed: {list(CUT_RULES)}")
    result, level = [], 1
    bounds = list(cuts) + [n]
    for i in range(n):
        while i >= bounds[level - 1]:
            level += 1
        result.append(level)
    return result


def _gap_cuts(values: np.ndarray, weights: np.ndarray, levels: int, min_share: float):
    """Start indices of levels 2..k: of the cuts whose levels each hold ``min_share`` of the
    weight, the one whose boundary gaps are widest in sum (ties: the wider narrowest gap).
    The sum, not the narrowest gap: wide gaps are where the NDS jumps whatever the draw, while
    which of two narrow gaps is narrower is the draw's (measured, docs/classifier.md)."""
    n = len(values)
    if math.comb(n - 1, levels - 1) > 2_000_000:
        raise ValueError(
            f"{n} kinds into {levels} levels: too many cuts to search; use cut=natural"
        )
    edges = np.concatenate([[0.0], np.cumsum(weights)])
    gaps = np.concatenate([[np.inf], values[:-1] - values[1:]])  # gaps[c]: before entry c
    least = min_share * edges[-1] - 1e-9
    best, best_score = None, (-np.inf, -np.inf)
    for cuts in itertools.combinations(range(1, n), levels - 1):
        bounds = (0, *cuts, n)
        if any(edges[b] - edges[a] < least for a, b in itertools.pairwise(bounds)):
            continue
        chosen = gaps[list(cuts)]
        score = (float(chosen.sum()), float(chosen.min()))
        if score > best_score:
            best, best_score = list(cuts), score
    if best is None:
        raise ValueError(
            f"no cut of {n} kinds into {levels} levels gives every level {min_share:.0%} of the "
            "training scenarios: lower levels.min_share or levels.count"
        )
    return best


def _fisher_cuts(values: np.ndarray, weights: np.ndarray, levels: int) -> list[int]:
    """Start indices of levels 2..k minimising the weighted within-group sum of squares."""
    n = len(values)
    w, wx, wxx = (
        np.concatenate([[0.0], np.cumsum(a)])
        for a in (weights, weights * values, weights * values**2)
    )

    def cost(i: int, j: int) -> float:  # entries i..j-1
        total = w[j] - w[i]
        return float(wxx[j] - wxx[i] - (wx[j] - wx[i]) ** 2 / total) if total > 0 else 0.0

    best = np.full((levels + 1, n + 1), np.inf)
    back = np.zeros((levels + 1, n + 1), dtype=int)
    best[0, 0] = 0.0
    for g in range(1, levels + 1):
        for j in range(g, n + 1):
            for i in range(g - 1, j):
                candidate = best[g - 1, i] + cost(i, j)
                if candidate < best[g, j] - 1e-15:
                    best[g, j], back[g, j] = candidate, i
    cuts, j = [], n
    for g in range(levels, 1, -1):
        j = int(back[g, j])
        cuts.append(j)
    return sorted(cuts)


def expected_nds(
    records,
    zoo,
    labeller: str,
    draws: int,
    seed: int,
    step_s: float,
    stream: str,
    workers: int = 1,
) -> np.ndarray:
    """(draws, scenarios) vehicle NDS of the labeller: independent emulator draws (seeds from
    ``seed``'s ``stream``), NaN for a scenario with no vehicle in range; ``workers`` > 1 runs
    the draws in that many processes (the same numbers: each draw has its own seed)."""
    seeds = [stream_seed_of(seed, stream, draw) for draw in range(draws)]
    arguments = [(records, zoo, labeller, s, step_s) for s in seeds]
    from enead.utils.progress import Progress

    bar = Progress(draws, f"labeller draws ({stream})", "draws")
    if workers <= 1 or draws < 2:
        rows = []
        for a in arguments:
            rows.append(_one_draw(*a))
            bar.advance()
    else:
        from concurrent.futures import ProcessPoolExecutor
        from multiprocessing import get_context

        with ProcessPoolExecutor(min(workers, draws), mp_context=get_context("spawn")) as pool:
            futures = [pool.submit(_one_draw, *a) for a in arguments]
            rows = []
            for future in futures:
                rows.append(future.result())
                bar.advance()
    bar.close()
    return np.array(rows, dtype=float).reshape(draws, len(records))


def _draws(records, zoo, settings: LevelSettings, seed: int, step_s: float, stream: str):
    """:func:`expected_nds` with the level settings' labeller, R and workers."""
    return expected_nds(
        records, zoo, settings.labeller, settings.draws, seed, step_s, stream, settings.workers
    )


def _one_draw(records, zoo, labeller: str, draw_seed: int, step_s: float) -> list[float]:
    from enead.perception import difficulty

    scores = difficulty.scenario_nds(records, zoo, labeller, None, draw_seed, step_s)
    return [np.nan if s["vehicle_nds"] is None else s["vehicle_nds"] for s in scores]


def _mean_over_draws(draws: np.ndarray) -> np.ndarray:
    """Each scenario's expected NDS (NaN where no draw has a vehicle in range)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns: NaN, as meant
        return np.nanmean(draws, axis=0)


def _std_over_draws(draws: np.ndarray) -> np.ndarray:
    """Each scenario's NDS std from draw to draw (NaN where no draw scored it)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns: NaN, as meant
        return np.nanstd(draws, axis=0)


def stream_seed_of(seed: int, stream: str, index: int) -> int:
    from enead.utils.run import stream_seed

    return int(stream_seed(seed, stream, index).generate_state(1)[0])


def cut_kinds(specs, nds: np.ndarray, settings: LevelSettings) -> tuple[dict[str, int], dict]:
    """kind -> level from the training scenarios' expected NDS (NaN: nothing to detect, left
    out), and each kind's mean NDS and training-scenario count."""
    kinds = _train_groups(specs, nds, settings.group_by)
    if len(kinds) < settings.count:
        raise ValueError(
            f"the training scenarios hold {len(kinds)} kinds ({'/'.join(settings.group_by)}): "
            f"too few for {settings.count} difficulty levels"
        )
    order = sorted(kinds, key=lambda k: (-np.mean(kinds[k]), k))
    means = np.array([np.mean(kinds[k]) for k in order])
    counts = np.array([len(kinds[k]) for k in order], dtype=float)
    # weighted by scenarios, the kind means' sum of squares is the scenarios' own within-level
    # sum of squares less a constant (the within-kind part): `natural` is exact over scenarios
    levels = cut_sorted(means, counts, settings.count, settings.cut, settings.min_share)
    table = dict(zip(order, levels, strict=True))
    stats = {
        k: {"nds_mean": float(m), "train_scenarios": int(c)}
        for k, m, c in zip(order, means, counts, strict=True)
    }
    return table, stats


def _train_groups(specs, nds: np.ndarray, group_by) -> dict[str, list[float]]:
    """kind (by ``group_by``) -> the expected NDS of its training scenarios that have one."""
    groups: dict[str, list[float]] = {}
    for scenario, value in zip(specs, nds, strict=True):
        if scenario.split == "train" and np.isfinite(value):
            groups.setdefault(kind_of(scenario, group_by), []).append(float(value))
    return groups


def cut_points(table: dict[str, int], stats: dict[str, dict]) -> list[float]:
    """NDS boundaries between the levels (k - 1, descending): midway between the last kind of
    a level and the first of the next, by their mean NDS."""
    levels = max(table.values())
    means = {n: [stats[k]["nds_mean"] for k, v in table.items() if v == n] for n in table.values()}
    return [(min(means[n]) + max(means[n + 1])) / 2.0 for n in range(1, levels)]


def _coarse_levels(specs, nds, group_by, cuts) -> dict[str, dict[str, int]]:
    """depth -> coarser kind (a ``group_by`` prefix) -> the level its training scenarios'
    mean NDS falls in: the fallback for a kind no training scenario had."""
    result: dict[str, dict[str, int]] = {}
    for depth in range(len(group_by) - 1, 0, -1):
        groups = _train_groups(specs, nds, group_by[:depth])
        result[str(depth)] = {
            k: 1 + sum(float(np.mean(v)) < c for c in cuts) for k, v in sorted(groups.items())
        }
    return result


def _paper_levels(nds: np.ndarray, count: int) -> np.ndarray:
    """The paper's rule on one score per scenario: sorted, cut into equal groups (0: no NDS)."""
    from enead.perception.difficulty import assign_levels

    kept = np.flatnonzero(np.isfinite(nds))
    result = np.zeros(len(nds), dtype=int)
    result[kept] = assign_levels(list(nds[kept]), count)
    return result


def build_levels(
    records, zoo, settings: LevelSettings, seed: int, step_s: float, fingerprint: list[str]
) -> dict[str, Any]:
    """The artefact's content: every scenario's expected NDS and level, the kind table, the
    per-level NDS with its interval, and (``retest``) how many levels other emulator seeds
    keep. Scenarios with no vehicle in range have nothing to detect: they take their kind's
    level but do not shape it."""
    specs = [r.spec for r in records]
    keys = [r.path.stem for r in records]
    draws = _draws(records, zoo, settings, seed, step_s, "level-draw")
    expected = _mean_over_draws(draws)
    table, kind_stats = cut_kinds(specs, expected, settings)
    cuts = cut_points(table, kind_stats)
    coarse = _coarse_levels(specs, expected, settings.group_by, cuts)
    lookup = Levels(
        None,
        {
            "levels": settings.count,
            "group_by": list(settings.group_by),
            "kind_levels": table,
            "coarse_levels": coarse,
        },
    )
    level = np.array([lookup.level_of(s) for s in specs])
    per_level = []
    for number in range(1, settings.count + 1):
        values = expected[(level == number) & np.isfinite(expected)]
        per_level.append(
            {
                "level": number,
                "scenarios": int((level == number).sum()),
                "kinds": sorted(k for k, v in table.items() if v == number),
                "nds_mean": float(values.mean()) if len(values) else None,
                "nds_ci95": mean_ci95(
                    values, random_state=seed + number, method="percentile", resamples=2000
                ),
            }
        )
    data: dict[str, Any] = {
        "format_version": FORMAT_VERSION,
        "kind": ARTEFACT_KIND,
        "emulated": True,  # the NDS comes from detector emulators
        "labeller": settings.labeller,
        "labeller_fingerprint": fingerprint,
        "levels": settings.count,
        "draws": settings.draws,
        "group_by": list(settings.group_by),
        "cut": settings.cut,
        "min_share": settings.min_share,
        "seed": seed,
        "kind_levels": table,
        "cut_points": cuts,
        "coarse_levels": coarse,
        "kinds": {k: {**kind_stats[k], "level": v} for k, v in table.items()},
        "per_level": per_level,
        "scenario_levels": {},
        "scenarios": [],
    }
    for key, scenario, value, first, number in zip(
        keys, specs, expected, draws[0], level, strict=True
    ):
        data["scenario_levels"][key] = int(number)
        data["scenarios"].append(
            {
                "key": key,
                "index": scenario.index,
                "split": scenario.split,
                "kind": kind_of(scenario, settings.group_by),
                "nds_expected": None if not np.isfinite(value) else float(value),
                "nds_single_draw": None if not np.isfinite(first) else float(first),
                "level": int(number),
                "kind_known": lookup.known(scenario),
            }
        )
    if settings.retest:
        data["retest"] = _retest(records, zoo, settings, seed, step_s, draws, table)
    return data


def _retest(
    records,
    zoo,
    settings: LevelSettings,
    seed: int,
    step_s: float,
    draws: np.ndarray,
    table: dict[str, int],
) -> dict[str, Any]:
    """The same definition with R other emulator draws on the same scenes (another seed
    stream): the share of scenarios whose level holds; the paper's single-draw rule beside."""
    specs = [r.spec for r in records]
    other = _draws(records, zoo, settings, seed, step_s, "level-retest")
    table_again, _ = cut_kinds(specs, _mean_over_draws(other), settings)
    kinds = [kind_of(s, settings.group_by) for s in specs]
    level = np.array([table.get(k, 0) for k in kinds])
    again = np.array([table_again.get(k, 0) for k in kinds])
    known = (level > 0) & (again > 0)
    first, second = _paper_levels(draws[0], settings.count), _paper_levels(other[0], settings.count)
    scored = (first > 0) & (second > 0)
    mean_first = _paper_levels(_mean_over_draws(draws), settings.count)
    mean_second = _paper_levels(_mean_over_draws(other), settings.count)
    return {
        "draws": settings.draws,
        "agreement": float((again[known] == level[known]).mean()) if known.any() else None,
        "kinds_changed": sorted(k for k in table if table_again.get(k) != table[k]),
        "single_draw_scenario_agreement": float((first[scored] == second[scored]).mean()),
        "expected_nds_scenario_agreement": float(
            (mean_first[scored] == mean_second[scored]).mean()
        ),
        "draw_std_nds": float(np.nanmean(_std_over_draws(draws))),
        "scenario_std_nds": float(np.nanstd(_mean_over_draws(draws))),
    }
