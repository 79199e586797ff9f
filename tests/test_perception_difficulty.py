"""Difficulty levels: one definition (the labeller's expected NDS over a scene kind), cut once,
stored in one artefact that every stage reads (enead.perception.levels)."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from enead.config import compose_groups
from enead.perception import difficulty, level_cut
from enead.perception.levels import Levels, LevelsError, LevelSettings, kind_of, levels_for
from enead.world.scenario import ScenarioSpec


def spec(index: int, condition: str, severity: int, density: float = 20.0, split="train"):
    return ScenarioSpec(
        index=index,
        seed=100 + index,
        lanes=3,
        speed_limit_mps=30.0,
        density_veh_per_km_lane=density,
        condition=condition,
        severity=severity,
        duration_s=6.0,
        split=split,
    )


def _brute_force(values, weights, levels):
    """Every way to cut the sorted entries into ``levels`` non-empty runs: the one of least
    weighted within-run sum of squares (the independent reference for Fisher's programme)."""
    best, best_cost = None, np.inf
    for cuts in itertools.combinations(range(1, len(values)), levels - 1):
        bounds = [0, *cuts, len(values)]
        cost = 0.0
        for a, b in itertools.pairwise(bounds):
            v, w = values[a:b], weights[a:b]
            mean = np.average(v, weights=w)
            cost += float(np.sum(w * (v - mean) ** 2))
        if cost < best_cost - 1e-12:
            best, best_cost = cuts, cost
    return [1 + sum(i >= c for c in best) for i in range(len(values))]


@pytest.mark.parametrize("trial", range(20))
def test_natural_cut_is_the_least_squares_cut(trial):
    rng = np.random.default_rng(trial)
    n, k = int(rng.integers(4, 10)), int(rng.integers(2, 5))
    values = np.sort(rng.uniform(0.2, 0.8, n))[::-1]
    weights = rng.integers(1, 30, n).astype(float)
    got = level_cut.cut_sorted(values, weights, min(k, n), "natural")
    assert got == _brute_force(values, weights, min(k, n))


def test_equal_cut_by_hand():
    # 8 kinds of 10 scenarios each, 4 levels: two kinds per level
    assert level_cut.cut_sorted(np.linspace(0.9, 0.2, 8), np.full(8, 10.0), 4, "equal") == [
        1, 1, 2, 2, 3, 3, 4, 4,
    ]  # fmt: skip
    # a heavy first kind holds half the scenarios: the first boundary stays at its edge
    assert level_cut.cut_sorted(np.array([0.9, 0.8, 0.7, 0.6]), np.array([6.0, 2, 2, 2]), 2,
                                "equal") == [1, 2, 2, 2]  # fmt: skip
    with pytest.raises(ValueError, match="cannot fill"):
        level_cut.cut_sorted(np.array([0.5]), np.array([1.0]), 2, "equal")


def test_gap_cut_puts_boundaries_in_the_widest_gaps_that_keep_every_level_its_share():
    values = np.array([0.9, 0.88, 0.6, 0.58, 0.3])
    assert level_cut.cut_sorted(values, np.ones(5), 3, "gaps") == [1, 1, 2, 2, 3]
    # the last kind alone is too small for a 25 % share: the narrowest gap must be used
    got = level_cut.cut_sorted(values, np.array([3.0, 3, 1, 1, 1]), 3, "gaps", min_share=0.25)
    assert got == [1, 2, 3, 3, 3]
    with pytest.raises(ValueError, match="gives every level 40%.*min_share"):
        level_cut.cut_sorted(values, np.ones(5), 3, "gaps", min_share=0.4)


def test_kinds_are_cut_by_their_training_scenarios_only():
    specs = [
        spec(0, "clear", 0), spec(1, "clear", 0), spec(2, "fog", 3), spec(3, "fog", 3),
        spec(4, "rain", 1), spec(5, "fog", 3, split="test"), spec(6, "night", 2, split="test"),
    ]  # fmt: skip
    nds = np.array([0.60, 0.62, 0.30, 0.34, 0.58, 0.99, np.nan])
    settings = LevelSettings(count=2, group_by=["condition", "severity"])
    table, stats = level_cut.cut_kinds(specs, nds, settings)
    assert table == {"clear/0": 1, "rain/1": 1, "fog/3": 2}  # the test fog (0.99) is not seen
    assert stats["fog/3"] == {"nds_mean": pytest.approx(0.32), "train_scenarios": 2}
    assert level_cut.cut_points(table, stats) == [pytest.approx((0.58 + 0.32) / 2)]


def _levels(table, coarse=None, count=3):
    return Levels(None, {"levels": count, "group_by": ["condition", "severity", "density_band"],
                         "kind_levels": table, "coarse_levels": coarse or {}})  # fmt: skip


def test_a_kind_without_training_scenarios_falls_back_to_its_coarser_kind_then_hardest():
    levels = _levels({"fog/3/medium": 3}, {"2": {"fog/3": 2}, "1": {"rain": 1}})
    assert levels.level_of(spec(0, "fog", 3, 20.0)) == 3 and levels.known(spec(0, "fog", 3))
    assert levels.level_of(spec(0, "fog", 3, 40.0)) == 2  # high band: condition and severity
    assert not levels.known(spec(0, "fog", 3, 40.0))
    assert levels.level_of(spec(0, "rain", 2)) == 1  # only the condition is known
    assert levels.level_of(spec(0, "snow", 2)) == 3  # nothing known: the hardest level
    assert kind_of(spec(0, "fog", 3, 40.0), ["condition", "density_band"]) == "fog/high"


def test_a_levels_file_is_checked_and_its_errors_name_it(tmp_path):
    missing = tmp_path / "levels.json"
    with pytest.raises(LevelsError, match="levels.json does not exist.*experiment=scenarios"):
        Levels.load(missing)
    missing.write_text("{not json")
    with pytest.raises(LevelsError, match=f"{missing}.*not readable JSON"):
        Levels.load(missing)
    missing.write_text(json.dumps({"kind": "something else"}))
    with pytest.raises(LevelsError, match="not an EneAD levels file"):
        Levels.load(missing)
    data = {"kind": "enead-levels", "format_version": 1, "levels": 2, "group_by": ["condition"],
            "kind_levels": {"fog": 3}, "scenario_levels": {}}  # fmt: skip
    missing.write_text(json.dumps(data))
    with pytest.raises(LevelsError, match=r"outside 1\.\.2"):
        Levels.load(missing)
    data["kind_levels"] = {"fog": 2}
    missing.write_text(json.dumps(data))
    loaded = Levels.load(missing)
    with pytest.raises(LevelsError, match="runs with levels"):
        loaded.check(LevelSettings(), "the classifier", [])  # cut with other settings


@pytest.mark.sumo
def test_the_artefact_is_cut_once_from_expected_nds_and_reused(tmp_path, monkeypatch):
    """On a small real dataset: each scenario's expected NDS is the mean of R draws of the
    labeller (seeded apart from each other), every scenario takes its kind's level, level 1
    is the easiest, and the cached artefact is read, not recomputed."""
    from enead.world.dataset import build_dataset
    from enead.world.scenario import ScenarioSetSettings

    _, shared = compose_groups("world", "energy", "perception")
    world, zoo = shared["world"], shared["perception"]
    dataset, _ = build_dataset(
        world, ScenarioSetSettings(count=12, duration_s=4.0), 0, shared["energy"], tmp_path
    )
    records = list(dataset)
    settings = LevelSettings(count=2, draws=3, group_by=["condition", "severity"], workers=1)
    seeds = []
    original = difficulty.scenario_nds

    def spy(records, zoo, labeller, cache_dir, seed, step_s):
        seeds.append(seed)
        return original(records, zoo, labeller, cache_dir, seed, step_s)

    monkeypatch.setattr(difficulty, "scenario_nds", spy)
    levels = levels_for(records, zoo, settings, 0, world.step_s, tmp_path, "a test")
    assert len(set(seeds)) == 6  # R draws and R retest draws, each its own seed
    draws = np.array(
        [[np.nan if s["vehicle_nds"] is None else s["vehicle_nds"] for s in
          original(records, zoo, "sparsebev", None, seed, world.step_s)] for seed in seeds[:3]]
    )  # fmt: skip
    by_key = {s["key"]: s for s in levels.data["scenarios"]}
    for record, column in zip(records, draws.T, strict=True):
        row = by_key[record.path.stem]
        if np.isfinite(column).any():
            assert row["nds_expected"] == pytest.approx(np.nanmean(column))
        assert row["level"] == levels.level_of(record.spec) == levels.scenario_level(row["key"])
    per_level = [row["nds_mean"] for row in levels.data["per_level"]]
    assert per_level[0] > per_level[1]  # level 1 is the easiest
    assert 0.0 <= levels.data["retest"]["agreement"] <= 1.0
    seeds.clear()
    again = levels_for(records, zoo, settings, 0, world.step_s, tmp_path, "a test")
    assert again.data == levels.data and not seeds  # the cached artefact
    given = levels_for([], zoo, LevelSettings(**{**settings.__dict__, "file": str(levels.path)}),
                       0, world.step_s, tmp_path, "a test")  # fmt: skip
    assert given.data == levels.data and not seeds


def test_the_packaged_default_levels_are_current():
    """The artefact a driving env reads when given no levels was cut with today's default
    settings and today's labeller emulator (a changed emulator or default makes it stale:
    refresh it as enead.perception.levels.DEFAULT_FILE says)."""
    from enead.perception.levels import DEFAULT_FILE, default_levels

    _, shared = compose_groups("perception", "levels")
    levels = default_levels(shared["levels"], shared["perception"])
    assert levels is not None, f"{DEFAULT_FILE} is stale"
    assert levels.count == 4 and len(levels.data["scenario_levels"]) == 640
    assert levels.data["retest"]["agreement"] >= 0.95  # the reproducibility target


@pytest.mark.slow
@pytest.mark.sumo
def test_the_packaged_default_levels_are_what_the_default_settings_cut(tmp_path):
    """Recomputed from the default dataset (640 clips of 20 s, about 8 minutes on 2 cores):
    the same kind table and scenario levels as the packaged file."""
    from enead.perception.levels import DEFAULT_FILE, Levels
    from enead.world.dataset import build_dataset
    from enead.world.scenario import ScenarioSetSettings

    _, shared = compose_groups("world", "energy", "perception", "levels")
    world = shared["world"]
    dataset, _ = build_dataset(world, ScenarioSetSettings(), 0, shared["energy"], tmp_path)
    levels = levels_for(list(dataset), shared["perception"], shared["levels"], 0, world.step_s,
                        tmp_path, "a test")  # fmt: skip
    packaged = Levels.load(DEFAULT_FILE)
    assert levels.data["kind_levels"] == packaged.data["kind_levels"]
    assert levels.data["scenario_levels"] == packaged.data["scenario_levels"]
