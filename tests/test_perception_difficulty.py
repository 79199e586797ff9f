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
