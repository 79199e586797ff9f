"""Which difficulty-level definition is reproducible: single draws, expected NDS, or kinds.

    .venv/bin/python tests/benchmarks/level_definition.py [scenarios] [draws]

An analysis, not a test (docs/classifier.md, "Difficulty levels"). On the default world's
scenario dataset (``scenarios`` clips of 20 s, seed 0; built or reused under
``$ENEAD_CACHE_DIR``) it draws the labeller (SparseBEV's emulator) ``draws`` times
in four independent sets (seed streams) and prints, for each definition of a level:

- ``retest``: the share of scenarios whose level holds when the labeller is rerun with other
  emulator seeds on the same scenes (the least over the six pairs of sets, and the mean);
- ``new scenes`` (kinds only): the share of scenarios whose level is the same when the kind
  table is cut from the even-indexed scenarios' training part or from the odd ones';
- per level, the mean expected NDS with its 95 % bootstrap interval, and how much of the
  scenarios' expected-NDS variance the kinds explain.

About 16 s per draw over 640 scenarios on 2 cores (dev-2c).
"""

from __future__ import annotations

import itertools
import os
import sys
import time
from pathlib import Path

import numpy as np

from enead.config import compose_groups
from enead.perception.level_cut import (
    _bootstrap_ci,
    _mean_over_draws,
    _paper_levels,
    cut_kinds,
    expected_nds,
)
from enead.perception.levels import LevelSettings, kind_of
from enead.world.dataset import build_dataset
from enead.world.scenario import ScenarioSetSettings


def kind_levels(specs, nds, settings, keep=None) -> np.ndarray:
    keep = np.ones(len(specs), bool) if keep is None else keep
    sub = [s for s, k in zip(specs, keep, strict=True) if k]
    table, _ = cut_kinds(sub, nds[keep], settings)
    return np.array([table.get(kind_of(s, settings.group_by), 0) for s in specs])


def agreement(a: np.ndarray, b: np.ndarray) -> float:
    known = (a > 0) & (b > 0)
    return float((a[known] == b[known]).mean())


def main(count: int = 640, draws: int = 8) -> None:
    cache = os.environ.get("ENEAD_CACHE_DIR", ".cache")
    _, shared = compose_groups("world", "energy", "perception")
    world, energy, zoo = shared["world"], shared["energy"], shared["perception"]
    records = list(
        build_dataset(world, ScenarioSetSettings(count=count), 0, energy, cache, workers=2)[0]
    )
    specs = [r.spec for r in records]
    start = time.perf_counter()
    sets, singles = _draw_sets(records, zoo, world.step_s, draws, Path(cache), count)
    print(
        f"{count} scenarios, 4 independent sets of {draws} draws; "
        f"{time.perf_counter() - start:.0f} s of draws"
    )
    pairs = list(itertools.combinations(range(len(sets)), 2))

    def retest(levels: list[np.ndarray]) -> str:
        values = [agreement(levels[i], levels[j]) for i, j in pairs]
        return f"retest {min(values):.3f} (least of {len(pairs)} pairs, mean {np.mean(values):.3f})"

    print(f"paper rule, single draws:        {retest([_paper_levels(x, 4) for x in singles])}")
    print(f"paper rule, mean of {draws} draws:    {retest([_paper_levels(x, 4) for x in sets])}")
    even = np.array([s.index % 2 == 0 for s in specs])
    rows = [
        (g, c, LevelSettings().min_share)
        for g in (["condition", "severity"], ["condition", "severity", "density_band"])
        for c in ("equal", "natural", "gaps")
    ]
    rows += [(["condition", "severity"], "gaps", share) for share in (0.05, 0.1, 0.12, 0.15)]
    for group_by, cut, share in rows:
        settings = LevelSettings(group_by=group_by, cut=cut, min_share=share)
        try:
            levels = [kind_levels(specs, x, settings) for x in sets]
        except ValueError as error:
            print(f"kinds {'/'.join(group_by)}, cut {cut}, min_share {share}: {error}")
            continue
        halves = [kind_levels(specs, sets[0], settings, keep) for keep in (even, ~even)]
        print(
            f"kinds {'/'.join(group_by)}, cut {cut}"
            + (f", min_share {share}" if cut == "gaps" else "")
            + f": {retest(levels)}, new scenes {agreement(*halves):.3f}, "
            f"kinds explain R^2 {_explained(specs, sets[0], group_by):.3f}"
        )
        for level in range(1, 5):
            values = sets[0][(levels[0] == level) & np.isfinite(sets[0])]
            ci = _bootstrap_ci(values, level)
            print(
                f"    level {level}: {len(values):3d} scenarios, NDS {values.mean():.3f} "
                f"[{ci[0]:.3f}, {ci[1]:.3f}]"
            )
    settings = LevelSettings()
    table, stats = cut_kinds(specs, sets[0], settings)
    print(f"default: group_by {settings.group_by}, cut {settings.cut}")
    print("kinds (default definition), best first:")
    for kind in sorted(stats, key=lambda k: -stats[k]["nds_mean"]):
        n, nds = stats[kind]["train_scenarios"], stats[kind]["nds_mean"]
        print(f"    {kind:22s} {nds:.3f}  n={n:3d}  level {table[kind]}")


def _draw_sets(records, zoo, step_s: float, draws: int, cache: Path, count: int):
    """Four independent sets of ``draws`` labeller draws (streams probe-a..d): each set's
    mean per scenario, and the first draw of sets c and d alone (single draws). Saved under
    ``<cache>/level_definition/``: a function of the dataset and the seeds."""
    saved = cache / "level_definition" / f"draws4-{count}-{draws}.npz"
    if saved.is_file():
        data = np.load(saved)
        return list(data["sets"]), list(data["singles"])
    raw = [
        expected_nds(records, zoo, "sparsebev", draws, 0, step_s, f"probe-{s}", workers=2)
        for s in "abcd"
    ]
    sets, singles = [_mean_over_draws(r) for r in raw], [raw[2][0], raw[3][0]]
    saved.parent.mkdir(parents=True, exist_ok=True)
    np.savez(saved, sets=np.array(sets), singles=np.array(singles))
    return sets, singles


def _explained(specs, nds, group_by) -> float:
    kinds = [kind_of(s, group_by) for s in specs]
    ok = np.isfinite(nds)
    means = {
        k: np.mean([v for kk, v in zip(kinds, nds, strict=True) if kk == k and np.isfinite(v)])
        for k in set(kinds)
    }
    fitted = np.array([means[k] for k in kinds])
    return float(1 - np.var(nds[ok] - fitted[ok]) / np.var(nds[ok]))


if __name__ == "__main__":
    main(*[int(a) for a in sys.argv[1:]])
