"""The fitted emulators meet their published figures on the calibration set.

The calibration set is EneAD's stand-in for nuScenes val: fixed clips (enead.perception.fit's
seed). The check emulates them with other random streams than the fit used, so it also
covers the emulators' sampling noise.
"""

from __future__ import annotations

import numpy as np
import pytest

from enead.config import VehicleEnergyParams, compose_groups
from enead.perception.calibrate import RATIO_TOLERANCE_NDS, TOLERANCE
from enead.perception.calibration import Evaluator, check
from enead.perception.fit import CALIBRATION_SEED
from enead.world.dataset import build_dataset
from enead.world.scenario import ScenarioSetSettings

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def setting(tmp_path_factory):
    _, shared = compose_groups("perception", "world")
    zoo, world = shared["perception"], shared["world"]
    dataset, _ = build_dataset(
        world,
        ScenarioSetSettings(count=32),
        CALIBRATION_SEED,
        VehicleEnergyParams(),
        tmp_path_factory.mktemp("c"),
        workers=2,
    )
    return zoo, Evaluator([r.load() for r in dataset], seed=CALIBRATION_SEED)


EMULATED = [
    "sparsebev",
    "sparsefusion",
    "bevfusion",
    "bevfusion_e",
    "bevfusion_fp16",
    "distillbev",
    "bevfusion_camera",
    "bevfusion_lidar",
]


@pytest.mark.parametrize("name", EMULATED)
def test_clean_figures_within_tolerance(setting, name):
    zoo, evaluator = setting
    model = zoo.model(name)
    emulated = evaluator.expected(model.emulator, evaluator.mix(zoo), "test-check")
    for metric, tolerance in TOLERANCE.items():
        published = getattr(model.published, metric)
        if published is not None:
            assert emulated[metric] == pytest.approx(published, abs=tolerance), metric


# Below this NDS the rarer classes (truck, bus) sit near the devkit's 10% recall floor, where
# a class's TP errors jump to 1: NDS is a step function of the detection rate there and the
# fit can only land within a step. Those harsh camera conditions (snow, deep night) are held
# to a wider band; docs/perception.md lists them.
RECALL_FLOOR_NDS = 0.3
WIDE_TOLERANCE_NDS = 0.06


# make test checks the camera-only SparseBEV (the most condition-sensitive, about 20 s);
# make test-full checks every model.
@pytest.mark.parametrize(
    "name", [n if n == "sparsebev" else pytest.param(n, marks=pytest.mark.slow) for n in EMULATED]
)
def test_condition_figures_within_tolerance(setting, name):
    zoo, evaluator = setting
    result = check(zoo.model(name), evaluator, zoo, "test-check")
    for condition, rows in result["conditions"].items():
        for row in rows:
            tolerance = (
                RATIO_TOLERANCE_NDS
                if row["published_nds"] >= RECALL_FLOOR_NDS
                else WIDE_TOLERANCE_NDS
            )
            assert row["emulated_nds"] == pytest.approx(row["published_nds"], abs=tolerance), (
                condition,
                row["severity"],
            )


def test_per_scenario_nds_spreads_with_difficulty(setting):
    zoo, evaluator = setting
    params = zoo.model("sparsebev").emulator
    hard = evaluator.metrics(params, evaluator.uniform("snow", 3), "spread").nds
    easy = evaluator.metrics(params, evaluator.uniform("clear", 0), "spread").nds
    assert easy - hard > 0.2
    per_clip = [
        evaluator.only(i).metrics(params, [("clear", 0)], "spread").nds
        for i in range(len(evaluator.clips))
        if len(evaluator.clips[i].gt)
    ]
    assert np.percentile(per_clip, 90) - np.percentile(per_clip, 10) > 0.1
