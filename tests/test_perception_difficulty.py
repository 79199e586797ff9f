"""Route difficulty: the unified detector's NDS on each route ranks it into levels."""

from __future__ import annotations

import dataclasses

import pytest

from enead.config import compose_groups
from enead.perception import difficulty
from enead.world.scenario import ScenarioSpec

pytestmark = pytest.mark.sumo


def route(index: int, condition: str, severity: int) -> ScenarioSpec:
    return ScenarioSpec(
        index=index,
        seed=100 + index,
        lanes=3,
        speed_limit_mps=30.0,
        density_veh_per_km_lane=20.0,
        condition=condition,
        severity=severity,
        duration_s=6.0,
    )


def test_dense_fog_routes_are_the_hard_level_and_levels_are_cached(tmp_path, monkeypatch):
    """SparseBEV, a camera model, loses most of its NDS in dense fog (its calibration to the
    published corruption figures): the fog routes must form the hard half."""
    _, shared = compose_groups("world", "energy", "perception")
    routes = [route(0, "clear", 0), route(1, "fog", 3), route(2, "clear", 0), route(3, "fog", 3)]
    arguments = (shared["world"], shared["energy"], shared["perception"], "sparsebev", 2)
    levels = difficulty.route_levels(routes, *arguments, tmp_path, seed=0)
    assert levels == [1, 2, 1, 2]

    class NoSimulation:
        def __init__(self, *args, **kwargs):
            raise AssertionError("levels were recomputed instead of read from the cache")

    monkeypatch.setattr("enead.world.sim.HighwaySimulation", NoSimulation)
    assert difficulty.route_levels(routes, *arguments, tmp_path, seed=0) == levels
    # a different route set is a different cache entry
    other = [dataclasses.replace(r, seed=r.seed + 1) for r in routes]
    with pytest.raises(AssertionError, match="recomputed"):
        difficulty.route_levels(other, *arguments, tmp_path, seed=0)


def test_dataset_cut_points_give_the_dataset_its_own_levels(tmp_path):
    """Cut points between a dataset's level groups reproduce scenario_levels on the dataset
    itself, and a route then gets its level by its NDS against them."""
    from enead.world.dataset import build_dataset
    from enead.world.scenario import ScenarioSetSettings

    _, shared = compose_groups("world", "energy", "perception")
    world, zoo = shared["world"], shared["perception"]
    dataset, _ = build_dataset(
        world, ScenarioSetSettings(count=8, duration_s=4.0), 0, shared["energy"], tmp_path
    )
    records = list(dataset)
    args = (zoo, "sparsebev", 3, tmp_path, 0, world.step_s)
    cuts = difficulty.dataset_cut_points(records, *args)
    assert len(cuts) == 2 and cuts[0] > cuts[1]
    scores = difficulty.scenario_nds(records, zoo, "sparsebev", tmp_path, 0, world.step_s)
    expected = difficulty.scenario_levels(records, *args)
    got = [
        None if s["vehicle_nds"] is None else difficulty.level_of(s["vehicle_nds"], cuts)
        for s in scores
    ]
    assert got == expected
    assert difficulty.level_of(None, cuts) == 1 and difficulty.level_of(0.0, cuts) == 3
    assert difficulty.level_of(1.0, cuts) == 1


def test_level_reliability_by_hand():
    labels = [1, 2, 3, 4]
    same = difficulty.level_reliability(labels, [labels, labels], 4)
    assert same == {"reruns": 2, "retest_agreement": 1.0, "ceiling_accuracy": 1.0}
    # reruns per scenario: (1, 2) label 1; (3, 3) label 2; (3, 2) label 3; (1, 4) label 4.
    # Agreements 1 + 0 + 1 + 1 of 8. Modal levels (ties: the lower) 1, 3, 2, 1: one right.
    got = difficulty.level_reliability(labels, [[1, 3, 3, 1], [2, 3, 2, 4]], 4)
    assert got["retest_agreement"] == pytest.approx(3 / 8)
    assert got["ceiling_accuracy"] == pytest.approx(1 / 4)
    with pytest.raises(ValueError, match="expected"):
        difficulty.level_reliability(labels, [[1, 2]], 4)
    with pytest.raises(ValueError, match="at least one rerun"):
        difficulty.level_reliability(labels, [], 4)


def test_level_reliability_matches_the_noise_model():
    """Each scene has a true level; every labeller run reports it with probability p, else
    one of the other k - 1 levels at random. Then a rerun agrees with a label with
    probability p^2 + (1 - p)^2 / (k - 1), and the modal rerun level (many reruns) is the
    true level, so it equals a label with probability p: the ceiling."""
    import numpy as np

    rng = np.random.default_rng(0)
    k, p, scenes, reruns = 4, 0.7, 4000, 15
    true = rng.integers(1, k + 1, scenes)

    def draw():
        wrong = 1 + (true - 1 + rng.integers(1, k, scenes)) % k  # any other level, uniform
        return np.where(rng.random(scenes) < p, true, wrong).tolist()

    got = difficulty.level_reliability(draw(), [draw() for _ in range(reruns)], k)
    assert got["retest_agreement"] == pytest.approx(p**2 + (1 - p) ** 2 / (k - 1), abs=0.01)
    assert got["ceiling_accuracy"] == pytest.approx(p, abs=0.02)
    # labels without any signal: chance, whatever the reruns say
    noise = difficulty.level_reliability(
        rng.integers(1, k + 1, scenes).tolist(), [draw() for _ in range(reruns)], k
    )
    assert noise["ceiling_accuracy"] == pytest.approx(1 / k, abs=0.02)


def test_rerun_levels_are_other_draws_of_the_same_labeller(tmp_path, monkeypatch):
    """Reruns use emulator seeds other than the labels' own, each cut by its own ranking;
    they are cached, and the same call gives the same levels."""
    from enead.world.dataset import build_dataset
    from enead.world.scenario import ScenarioSetSettings

    _, shared = compose_groups("world", "energy", "perception")
    world, zoo = shared["world"], shared["perception"]
    dataset, _ = build_dataset(
        world, ScenarioSetSettings(count=8, duration_s=4.0), 0, shared["energy"], tmp_path
    )
    records = list(dataset)
    seeds = []
    original = difficulty.scenario_nds

    def spy(records, zoo, labeller, cache_dir, seed, step_s):
        seeds.append((cache_dir, seed))
        return original(records, zoo, labeller, cache_dir, seed, step_s)

    monkeypatch.setattr(difficulty, "scenario_nds", spy)
    runs = difficulty.rerun_levels(records, zoo, "sparsebev", 2, 0, world.step_s, 3, tmp_path)
    assert len(runs) == 3 and all(len(run) == len(records) for run in runs)
    assert len({s for _, s in seeds}) == 3 and 0 not in {s for _, s in seeds}
    assert all(cache_dir is None for cache_dir, _ in seeds)  # nothing written per rerun
    nds = [spy(records, zoo, "sparsebev", None, s, world.step_s) for _, s in seeds[:3]]
    for run, scores in zip(runs, nds, strict=True):
        assert run == difficulty._cut([s["vehicle_nds"] for s in scores], 2)
    seeds.clear()
    again = difficulty.rerun_levels(records, zoo, "sparsebev", 2, 0, world.step_s, 3, tmp_path)
    assert again == runs and not seeds  # read from the cache
