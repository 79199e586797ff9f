"""The scenario dataset: deterministic, split by scenario, cached, and never loads a bad file."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from omegaconf import OmegaConf

from enead.config import VehicleEnergyParams, config_dir, validate_node
from enead.world.clip import Clip, ClipFormatError
from enead.world.config import WorldConfig
from enead.world.dataset import build_dataset, load_manifest
from enead.world.scenario import ScenarioSetSettings, draw_scenarios

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def world() -> WorldConfig:
    node = OmegaConf.load(config_dir() / "world" / "highway.yaml")
    node.warmup_s = 5.0
    return validate_node(node, WorldConfig, "world")


SMALL = ScenarioSetSettings(count=5, duration_s=2.0)


def test_scenarios_are_a_function_of_the_seed_and_split_by_scenario(world):
    settings = ScenarioSetSettings(count=200, duration_s=2.0)
    first, again = draw_scenarios(world, settings, 7), draw_scenarios(world, settings, 7)
    assert first == again
    assert draw_scenarios(world, settings, 8) != first
    test = [s for s in first if s.split == "test"]
    assert len(test) == pytest.approx(40, abs=2)  # 4:1
    # every density band and condition on both sides
    for attribute in ("density_band", "condition"):
        kinds = {getattr(s, attribute) for s in first}
        assert kinds == {getattr(s, attribute) for s in test}
    counts = {
        band: sum(s.density_band == band for s in first) for band in ("low", "medium", "high")
    }
    assert max(counts.values()) - min(counts.values()) <= 1
    shares = {c: np.mean([s.condition == c for s in first]) for c in world.conditions.probabilities}
    for condition, probability in world.conditions.probabilities.items():
        assert shares[condition] == pytest.approx(probability, abs=0.1)
    assert all(s.severity == 0 for s in first if s.condition == "clear")
    assert {s.severity for s in first if s.condition != "clear"} == {1, 2, 3}


def test_longer_test_routes_change_only_the_test_splits_length(world):
    """`test_duration_s` lengthens the test scenarios alone: the same scenes (seed, road,
    traffic, conditions) and the same split, training scenarios untouched."""
    from dataclasses import replace

    settings = ScenarioSetSettings(count=60, duration_s=40.0)
    short = draw_scenarios(world, settings, 0)
    long = draw_scenarios(world, replace(settings, test_duration_s=120.0), 0)
    assert [s.split for s in long] == [s.split for s in short]
    for a, b in zip(short, long, strict=True):
        assert b.duration_s == (120.0 if a.split == "test" else 40.0)
        assert replace(b, duration_s=a.duration_s) == a
    assert sum(s.split == "test" for s in long) == 12


def test_build_reuses_the_cache_and_is_deterministic(world, tmp_path):
    energy = VehicleEnergyParams()
    dataset, stats = build_dataset(world, SMALL, 3, energy, tmp_path / "a", workers=2)
    assert stats == {**stats, "reused": 0, "generated": 5}
    assert len(dataset) == 5 and all(r.frames == 40 for r in dataset)
    assert {r.spec.split for r in dataset} <= {"train", "test"}
    again, stats = build_dataset(world, SMALL, 3, energy, tmp_path / "a", workers=2)
    assert stats["reused"] == 5 and stats["generated"] == 0
    assert [r.sha256 for r in again] == [r.sha256 for r in dataset]
    elsewhere, _ = build_dataset(world, SMALL, 3, energy, tmp_path / "b", workers=0)
    assert [r.sha256 for r in elsewhere] == [r.sha256 for r in dataset]  # same seed, same data
    loaded = load_manifest(again.manifest_path)
    assert [r.sha256 for r in loaded] == [r.sha256 for r in dataset]
    clip = loaded.scenarios[0].load()
    assert clip.frame_box_start[-1] == clip.boxes
    frame = clip.frame_slice(0)
    assert clip.box_center[frame].shape[1] == 3 and clip.box_size_wlh[frame].shape[1] == 3


def test_a_partial_or_corrupt_clip_is_rebuilt_never_loaded(world, tmp_path):
    energy = VehicleEnergyParams()
    dataset, _ = build_dataset(world, SMALL, 4, energy, tmp_path, workers=0)
    victim = dataset.scenarios[2]
    data = victim.path.read_bytes()
    victim.path.write_bytes(data[: len(data) // 2])  # an interrupted write
    with pytest.raises(ClipFormatError, match=victim.path.name):
        Clip.load(victim.path)
    with pytest.raises(ClipFormatError, match="missing, partial or changed"):
        load_manifest(dataset.manifest_path)
    rebuilt, stats = build_dataset(world, SMALL, 4, energy, tmp_path, workers=0)
    assert stats["generated"] == 1 and stats["reused"] == 4
    assert rebuilt.scenarios[2].sha256 == victim.sha256  # the same clip, regenerated
    rebuilt.scenarios[2].load()


def test_world_change_uses_a_fresh_cache_folder(world, tmp_path):
    energy = VehicleEnergyParams()
    first, _ = build_dataset(world, replace(SMALL, count=1), 5, energy, tmp_path, workers=0)
    other = replace(world, warmup_s=6.0)
    second, stats = build_dataset(other, replace(SMALL, count=1), 5, energy, tmp_path, workers=0)
    assert stats["generated"] == 1
    assert first.scenarios[0].path.parent != second.scenarios[0].path.parent
