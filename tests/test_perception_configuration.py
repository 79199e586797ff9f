"""Configurations: knob checks, key frames, constant-velocity filling, cost, shared caches."""

from __future__ import annotations

import numpy as np
import pytest

from enead.config import (
    DeviceProfile,
    VehicleEnergyParams,
    compose_groups,
)
from enead.energy.perception import ene_p_kwh_per_100km
from enead.perception.configuration import (
    Configuration,
    ConfigurationEvaluator,
    fill_linear,
    key_frames,
)
from enead.perception.nds import Boxes
from enead.world.clip import Clip
from enead.world.dataset import build_dataset
from enead.world.scenario import ScenarioSetSettings


def composed(*overrides):
    return compose_groups("perception", "world", "knobs", overrides=overrides)[1]


@pytest.fixture(scope="module")
def shared():
    return composed()


@pytest.fixture(scope="module")
def records(shared, tmp_path_factory):
    dataset, _ = build_dataset(
        shared["world"],
        ScenarioSetSettings(count=3, duration_s=6.0),
        11,
        VehicleEnergyParams(),
        tmp_path_factory.mktemp("c"),
        workers=0,
    )
    return list(dataset)


def test_knobs_are_checked(shared):
    zoo, skips = shared["perception"], shared["knobs"].knobs["skip"]
    assert Configuration.from_knobs(
        {"model": "bevfusion", "skip": 3, "interpolation": "linear"}, zoo, skips
    ) == Configuration("bevfusion", 3, "linear")
    bad = [
        ({"model": "yolo", "skip": 0, "interpolation": "linear"}, "unknown perception model"),
        ({"model": "bevfusion", "skip": 12, "interpolation": "linear"}, "outside the knob"),
        ({"model": "bevfusion", "skip": -1, "interpolation": "linear"}, "integer >= 0"),
        ({"model": "bevfusion", "skip": 1, "interpolation": "cubic"}, "interpolation 'cubic'"),
        ({"model": "bevfusion", "skip": 1, "interpolation": "linear", "res": 2}, "unknown knob"),
    ]
    for knobs, message in bad:
        with pytest.raises(ValueError, match=message):
            Configuration.from_knobs(knobs, zoo, skips)


def test_key_frames():
    mask, key_of = key_frames(10, 2)
    assert mask.tolist() == [1, 0, 0, 1, 0, 0, 1, 0, 0, 1]
    assert key_of.tolist() == [0, 0, 0, 3, 3, 3, 6, 6, 6, 9]


def straight_clip(frames: int, ego_speed: float) -> Clip:
    """A synthetic clip: the ego drives along +x at constant speed, no boxes."""
    t = np.arange(frames) * 0.05
    zeros = np.zeros(frames)
    empty = np.zeros((0, 3), dtype=np.float32)
    return Clip(
        t,
        np.column_stack([ego_speed * t, zeros]),
        zeros,
        np.full(frames, ego_speed),
        zeros,
        zeros.astype(np.int8),
        zeros,
        ego_speed * t,
        np.zeros(frames + 1, dtype=np.int64),
        empty,
        empty,
        np.zeros(0),
        np.zeros((0, 2)),
        np.zeros(0, dtype=np.int8),
        np.zeros(0, dtype=np.int64),
        np.zeros(0),
        np.zeros(0),
        np.zeros(0),
        np.zeros(2),
    )


def test_linear_filling_moves_boxes_and_compensates_the_ego_motion():
    clip = straight_clip(10, ego_speed=20.0)
    # frame 0: a car 10 m ahead at 25 m/s, one 5 m left standing still
    key = Boxes(
        np.array([0, 0]),
        np.array([[10.0, 0.0, 0.8], [0.0, 5.0, 0.8]]),
        np.ones((2, 3)),
        np.zeros(2),
        np.array([[25.0, 0.0], [0.0, 0.0]]),
        np.zeros(2, int),
        np.array([1, 2]),
        np.array([0.9, 0.8]),
    )
    _, key_of = key_frames(10, 9)
    filled = fill_linear(clip, key, key_of)
    assert len(filled) == 20
    last = filled.select(filled.frame == 9)
    # 0.45 s later: the car gained 5 m/s x 0.45 s on the ego, the standing one fell back 9 m
    np.testing.assert_allclose(last.translation[:, :2], [[12.25, 0.0], [-9.0, 5.0]], atol=1e-9)
    np.testing.assert_allclose(last.velocity, key.velocity, atol=1e-12)  # own velocities


def test_skip_zero_costs_every_frame_and_skipping_divides_it(shared, records):
    zoo = shared["perception"]
    evaluator = ConfigurationEvaluator(zoo, DeviceProfile(), records)
    every = evaluator.evaluate(Configuration("bevfusion", 0, "linear"))
    gflops = zoo.model("bevfusion").cost.gflops_per_run
    assert every.flops_per_s == pytest.approx(gflops * 1e9 * 20)
    fifth = evaluator.evaluate(Configuration("bevfusion", 4, "linear"))
    assert fifth.flops_per_s == pytest.approx(gflops * 1e9 * 4)
    half = evaluator.evaluate(Configuration("bevfusion_fp16", 0, "linear"))
    assert half.flops_per_s == pytest.approx(every.flops_per_s / 2)  # FP16 counts 0.5
    assert every.ene_p_kwh_per_100km == pytest.approx(
        ene_p_kwh_per_100km(
            every.flops_per_s * every.frames * 0.05, every.distance_km, DeviceProfile()
        )
    )
    assert 0.0 < fifth.vehicle_nds <= 1.0 and every.frames == fifth.frames
    assert evaluator.cache.emulations == 2 * len(records)  # bevfusion once, fp16 once


def test_detections_are_shared_and_cached_on_disk(shared, records, tmp_path):
    zoo = shared["perception"]
    first = ConfigurationEvaluator(zoo, DeviceProfile(), records, tmp_path, seed=1)
    a = first.evaluate(Configuration("sparsebev", 3, "linear"))
    first.evaluate(Configuration("sparsebev", 7, "linear"))
    assert first.cache.emulations == len(records)
    files = sorted((tmp_path / "detections").glob("*.npz"))
    assert len(files) == len(records)
    files[0].write_bytes(b"garbage")  # a corrupt cache entry is recomputed, not loaded
    second = ConfigurationEvaluator(zoo, DeviceProfile(), records, tmp_path, seed=1)
    b = second.evaluate(Configuration("sparsebev", 3, "linear"))
    assert second.cache.emulations == 1
    assert b.vehicle_nds == a.vehicle_nds


def test_draws_average_independent_emulator_draws(shared, records, tmp_path):
    """draws = 3: the mean of three independent emulator draws, draw 0 being the single
    evaluation's own (same cache key, same numbers), with the mean NDS's standard error;
    each draw cached under its own key."""
    zoo = shared["perception"]
    configuration = Configuration("sparsebev", 2, "linear")
    single = ConfigurationEvaluator(zoo, DeviceProfile(), records, tmp_path, seed=1)
    once = single.evaluate(configuration)
    assert once.draws == 1 and once.vehicle_nds_sem is None
    three = ConfigurationEvaluator(zoo, DeviceProfile(), records, tmp_path, seed=1, draws=3)
    per_draw = [three.evaluate_draw(configuration, d) for d in range(3)]
    assert per_draw[0].summary() == once.summary()
    nds = [r.vehicle_nds for r in per_draw]
    assert len(set(nds)) == 3  # independent draws
    mean = three.evaluate(configuration)
    assert mean.draws == 3 and mean.frames == once.frames
    assert mean.vehicle_nds == pytest.approx(np.mean(nds), abs=1e-12)
    assert mean.map == pytest.approx(np.mean([r.map for r in per_draw]), abs=1e-12)
    assert mean.vehicle_nds_sem == pytest.approx(np.std(nds, ddof=1) / np.sqrt(3), rel=1e-9)
    assert mean.flops_per_s == once.flops_per_s  # the cost does not depend on the draw
    assert three.cache.emulations == 2 * len(records)  # draw 0 came from the disk
    assert len(list((tmp_path / "detections").glob("*.npz"))) == 3 * len(records)
    with pytest.raises(ValueError, match="draws = 0"):
        ConfigurationEvaluator(zoo, DeviceProfile(), records, draws=0)


def test_target_sem_takes_the_draws_steins_two_stage_rule_asks_for(shared, records, tmp_path):
    """With target_sem the first ``draws`` are a pilot: its NDS std s sets the total,
    ceil((s / target)^2) draws, between the pilot's count and max_draws."""
    zoo = shared["perception"]
    configuration = Configuration("sparsebev", 1, "linear")
    plain = ConfigurationEvaluator(zoo, DeviceProfile(), records, tmp_path, seed=2)
    nds = [plain.evaluate_draw(configuration, d).vehicle_nds for d in range(8)]
    pilot_std = np.std(nds[:3], ddof=1)
    for target, want in ((pilot_std / np.sqrt(5.5), 6), (1.0, 3), (pilot_std / 100, 8)):
        evaluator = ConfigurationEvaluator(
            zoo, DeviceProfile(), records, tmp_path, seed=2, draws=3, target_sem=target, max_draws=8
        )
        result = evaluator.evaluate(configuration)
        assert result.draws == want, target
        assert result.vehicle_nds == pytest.approx(np.mean(nds[:want]), abs=1e-12)
        assert result.vehicle_nds_sem == pytest.approx(
            np.std(nds[:want], ddof=1) / np.sqrt(want), rel=1e-9
        )
    for bad, match in (
        ({"draws": 1, "target_sem": 0.002}, "at least 2 draws"),
        ({"draws": 4, "target_sem": 0.002, "max_draws": 3}, "max_draws = 3"),
        ({"draws": 4, "target_sem": 0.0}, "target_sem = 0.0"),
    ):
        with pytest.raises(ValueError, match=match):
            ConfigurationEvaluator(zoo, DeviceProfile(), records, **bad)


def test_the_sweepers_known_cost_is_the_evaluators_flops_count(shared, records):
    """enead.tuning.experiment.exact_flops_per_s, computed before any run, equals the FLOPs/s
    the evaluator counts (6 s clips: 120 frames, so skips that do not divide them too), with
    FP16 counted at the device's weight; a model with condition branches is refused."""
    from enead.config import ConfigError
    from enead.tuning.experiment import exact_flops_per_s

    cfg, _ = compose_groups(
        "perception",
        "world",
        "device",
        overrides=["+experiment=tune", "tune.dataset.duration_s=6.0"],
    )
    evaluator = ConfigurationEvaluator(shared["perception"], DeviceProfile(), records)
    assert {r.load().frames for r in records} == {120}
    for model in ("sparsebev", "bevfusion_e", "bevfusion_fp16"):
        for skip in (0, 1, 6, 9):
            measured = evaluator.evaluate(Configuration(model, skip, "linear")).flops_per_s
            known = exact_flops_per_s({"tune.model": model, "tune.skip": skip}, cfg)
            assert known == pytest.approx(measured, rel=1e-12), (model, skip)
    with pytest.raises(ConfigError, match="'ecofusion' runs a branch per condition"):
        exact_flops_per_s({"tune.model": "ecofusion", "tune.skip": 0}, cfg)


def test_gated_model_runs_the_branch_of_each_condition(shared, records):
    zoo = shared["perception"]
    evaluator = ConfigurationEvaluator(zoo, DeviceProfile(), records)
    result = evaluator.evaluate(Configuration("ecofusion", 0, "linear"))
    branches = {
        zoo.model(zoo.model("ecofusion").branches[r.spec.condition]).cost.gflops_per_run
        for r in records
    }
    expected = (
        np.mean(
            [
                zoo.model(zoo.model("ecofusion").branches[r.spec.condition]).cost.gflops_per_run
                for r in records
            ]
        )
        * 1e9
        * 20
    )
    assert min(branches) * 2e10 <= result.flops_per_s <= max(branches) * 2e10
    assert result.flops_per_s == pytest.approx(expected, rel=0.02)  # clips of equal length


def test_prediction_without_a_predictor_says_what_to_do(shared, records):
    evaluator = ConfigurationEvaluator(shared["perception"], DeviceProfile(), records)
    with pytest.raises(RuntimeError, match=r"\+experiment=predictor"):
        evaluator.evaluate(Configuration("sparsebev", 3, "prediction"))


def test_parallel_evaluation_equals_sequential(shared, records, tmp_path):
    zoo = shared["perception"]
    configurations = [Configuration("sparsebev", s, "linear") for s in (0, 3, 6)] + [
        Configuration("bevfusion", 2, "linear")
    ]
    sequential = ConfigurationEvaluator(zoo, DeviceProfile(), records, tmp_path).evaluate_many(
        configurations
    )
    parallel = ConfigurationEvaluator(zoo, DeviceProfile(), records, tmp_path).evaluate_many(
        configurations, workers=2
    )
    assert [r.summary() for r in parallel] == [r.summary() for r in sequential]
    with pytest.raises(ValueError, match="give the evaluator a cache_dir"):
        ConfigurationEvaluator(zoo, DeviceProfile(), records).evaluate_many(configurations, 2)


@pytest.mark.sumo
def test_a_truncated_cached_detection_file_is_recomputed(tmp_path):
    """A cache file cut short by a crash (a truncated npz is a zipfile.BadZipFile, not an
    OSError) is detected, recomputed and rewritten: the same boxes, no crash."""
    from enead.config import compose_groups
    from enead.perception.configuration import DetectionCache
    from enead.world.dataset import build_dataset
    from enead.world.scenario import ScenarioSetSettings

    _, shared = compose_groups("world", "energy", "perception")
    dataset, _ = build_dataset(
        shared["world"], ScenarioSetSettings(count=1, duration_s=3.0), 0, shared["energy"],
        tmp_path,
    )  # fmt: skip
    (record,) = list(dataset)
    model = shared["perception"].model("sparsebev")
    first = DetectionCache(tmp_path, 0).get(model, record, record.load())
    (path,) = (tmp_path / "detections").glob("*.npz")
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    again = DetectionCache(tmp_path, 0).get(model, record, record.load())
    assert np.array_equal(again.translation, first.translation)
    with np.load(path) as data:  # rewritten whole
        assert np.array_equal(data["translation"], first.translation)
