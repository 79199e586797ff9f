"""The real-data path on a tiny nuScenes-format fixture the tests write themselves."""

from __future__ import annotations

import json

import numpy as np
import pytest

from enead.config import DeviceProfile, compose_groups
from enead.perception.configuration import Configuration
from enead.perception.nds import DIST_TH_TP, DIST_THRESHOLDS, MIN_PRECISION, MIN_RECALL, TP_METRICS
from enead.perception.results import NuScenesBackend, ResultsFileError, read_results

from .nuscenes_fixture import results_file, write_dataroot


@pytest.fixture(scope="module")
def backend(tmp_path_factory):
    root = tmp_path_factory.mktemp("nuscenes")
    write_dataroot(root)
    zoo = compose_groups("perception")[1]["perception"]
    return NuScenesBackend(root, "v1.0-mini", "mini_val", zoo, DeviceProfile())


def devkit_vehicle_nds(backend, path) -> float:
    """The devkit's own path from the files: load_prediction, add_center_dist, filter,
    accumulate / calc_ap / calc_tp over the vehicle classes present."""
    from nuscenes.eval.common.loaders import add_center_dist, filter_eval_boxes, load_prediction
    from nuscenes.eval.common.utils import center_distance
    from nuscenes.eval.detection.algo import accumulate, calc_ap, calc_tp
    from nuscenes.eval.detection.data_classes import DetectionBox

    pred, _ = load_prediction(str(path), 500, DetectionBox, verbose=False)
    pred = filter_eval_boxes(
        backend.nusc, add_center_dist(backend.nusc, pred), backend.class_range, verbose=False
    )
    gt = backend.gt_eval
    present = sorted({b.detection_name for b in gt.all} & {"car", "truck", "bus"})
    aps, errors = [], {m: [] for m in TP_METRICS}
    for name in present:
        data = {t: accumulate(gt, pred, name, center_distance, t) for t in DIST_THRESHOLDS}
        aps.append(np.mean([calc_ap(data[t], MIN_RECALL, MIN_PRECISION) for t in data]))
        for metric in TP_METRICS:
            errors[metric].append(calc_tp(data[DIST_TH_TP], MIN_RECALL, metric))
    tp = [max(1 - np.nanmean(v), 0) for v in errors.values()]
    return (5 * np.mean(aps) + sum(tp)) / 10


def test_ground_truth_comes_from_the_devkit(backend):
    (scene,) = backend.scenes
    assert scene.name == "scene-0103" and scene.frames == 8
    np.testing.assert_allclose(np.diff(scene.time_s), 0.5)
    counts = np.bincount(backend.gt[0].frame, minlength=8)
    assert counts.tolist() == [3] * 7 + [2]  # the pedestrian is no vehicle; a car without points


@pytest.mark.parametrize("noise", [0.0, 0.4])
def test_nds_equals_the_devkit_on_the_files(backend, tmp_path, noise):
    path = results_file(tmp_path / "r.json", backend, noise=noise, seed=3)
    ours = backend.evaluate(Configuration("bevfusion", 0, "linear"), {"bevfusion": path})
    assert ours.vehicle_nds == pytest.approx(devkit_vehicle_nds(backend, path), abs=1e-9)
    if noise == 0.0:
        assert ours.vehicle_nds == pytest.approx(1.0, abs=0.02)  # up to the attribute errors


def test_knobs_and_cost_on_the_results(backend, tmp_path):
    path = results_file(tmp_path / "r.json", backend)
    every = backend.evaluate(Configuration("bevfusion", 0, "linear"), {"bevfusion": path})
    skipping = backend.evaluate(Configuration("bevfusion", 1, "linear"), {"bevfusion": path})
    gflops = backend.zoo.model("bevfusion").cost.gflops_per_run
    assert every.flops_per_s == pytest.approx(gflops * 1e9 * 2)  # 2 Hz samples
    assert skipping.flops_per_s == pytest.approx(gflops * 1e9)
    # constant-velocity filling from exact velocities keeps the boxes where they are
    assert skipping.vehicle_nds == pytest.approx(every.vehicle_nds, abs=0.05)
    assert every.distance_km == pytest.approx(0.035)
    with pytest.raises(ValueError, match="needs 20 Hz tracks"):
        backend.evaluate(Configuration("bevfusion", 1, "prediction"), {"bevfusion": path})


def test_bad_results_files_name_the_record(backend, tmp_path):
    missing = results_file(tmp_path / "m.json", backend, drop="sample3")
    with pytest.raises(ResultsFileError, match="'sample3' of the split has no entry"):
        backend.detections(missing)
    good = json.loads(results_file(tmp_path / "g.json", backend).read_text())
    box = good["results"]["sample1"][0]
    cases = {
        "unknown class 'tank'": {**box, "detection_name": "tank"},
        "'translation' must hold finite numbers": {**box, "translation": [1.0, float("nan"), 0.0]},
        "'size' must be a list of 3": {**box, "size": [1.0, 2.0]},
        "'detection_score' must be a finite number": {**box, "detection_score": "high"},
    }
    for message, bad in cases.items():
        data = json.loads(json.dumps(good))
        data["results"]["sample1"][0] = bad
        path = tmp_path / "bad.json"
        path.write_text(json.dumps(data).replace("NaN", "NaN"))
        with pytest.raises(ResultsFileError, match=r"results\['sample1'\]\[0\]: " + message):
            read_results(path)
    broken = tmp_path / "broken.json"
    broken.write_text('{"results": {\n  "sample0": [\n}')
    with pytest.raises(ResultsFileError, match="malformed JSON at line 3"):
        read_results(broken)
    extra = results_file(tmp_path / "x.json", backend, elsewhere=[])
    with pytest.raises(ResultsFileError, match="'elsewhere' is not in the split"):
        backend.detections(extra)


def test_nan_velocities_count_as_the_devkit_counts_them(tmp_path):
    """A velocity nuScenes does not know is NaN, and the devkit skips its error: the project
    set ground-truth NaNs to 0 (NDS 0.890 against the devkit's 0.990 on two boxes) and
    refused NaN predictions, which the devkit accepts."""
    import math

    root = tmp_path / "nuscenes"
    write_dataroot(root)
    zoo = compose_groups("perception")[1]["perception"]
    backend = NuScenesBackend(root, "v1.0-mini", "mini_val", zoo, DeviceProfile())
    tokens = backend.scenes[0].sample_tokens
    for token in tokens[2:5]:  # ground truth without a velocity
        backend.gt_eval[token][0].velocity = (math.nan, math.nan)
    backend.gt = backend.ground_truth()
    path = results_file(tmp_path / "r.json", backend, noise=0.2, seed=5)
    data = json.loads(path.read_text())
    rng = np.random.default_rng(0)
    for boxes in data["results"].values():  # velocity errors that differ box to box
        for box in boxes:
            box["velocity"] = (np.array(box["velocity"]) + rng.normal(0, 1.0, 2)).tolist()
    for token in tokens[4:7]:  # predictions without one
        data["results"][token][1]["velocity"] = [math.nan, math.nan]
    path.write_text(json.dumps(data))  # NaN as JSON's NaN literal, which both read
    for skip in (0, 1):
        ours = backend.evaluate(Configuration("bevfusion", skip, "linear"), {"bevfusion": path})
        assert math.isfinite(ours.vehicle_nds)
    ours = backend.evaluate(Configuration("bevfusion", 0, "linear"), {"bevfusion": path})
    assert ours.vehicle_nds == pytest.approx(devkit_vehicle_nds(backend, path), abs=1e-9)
    # the ground truth's NaNs alone (the predictions all known) also count as the devkit's
    for token in tokens[4:7]:
        data["results"][token][1]["velocity"] = [0.5, -0.5]
    path.write_text(json.dumps(data))
    ours = backend.evaluate(Configuration("bevfusion", 0, "linear"), {"bevfusion": path})
    assert ours.vehicle_nds == pytest.approx(devkit_vehicle_nds(backend, path), abs=1e-9)


def test_more_boxes_than_the_devkit_allows_per_sample_are_refused(backend, tmp_path):
    from nuscenes.eval.common.loaders import load_prediction
    from nuscenes.eval.detection.data_classes import DetectionBox

    token = backend.scenes[0].sample_tokens[0]
    box = backend.gt_eval[token][0].serialize()
    box.update(detection_score=0.5, velocity=[0.0, 0.0])
    for count in (500, 501):
        data = {"meta": {}, "results": {t: [] for t in backend.gt_eval.sample_tokens}}
        data["results"][token] = [dict(box) for _ in range(count)]
        path = tmp_path / f"r{count}.json"
        path.write_text(json.dumps(data))
        if count == 500:  # both read it
            load_prediction(str(path), 500, DetectionBox)
            read_results(path)
            continue
        with pytest.raises(AssertionError, match="Only <= 500 boxes per sample"):
            load_prediction(str(path), 500, DetectionBox)
        with pytest.raises(ResultsFileError, match=r"has 501 boxes; nuScenes allows at most 500"):
            read_results(path)


def test_boxes_on_the_range_circle_count_as_the_devkit_counts_them(backend, tmp_path):
    """50 extra cars per sample placed on the 50 m circle around the sample's ego pose (in
    nuScenes' global frame): the devkit keeps those its ego_dist puts below 50 m, and so
    does the backend (before 2026-12-18 it filtered in the ego frame with np.hypot: another
    count, another NDS)."""
    from nuscenes.eval.common.loaders import add_center_dist, filter_eval_boxes, load_prediction
    from nuscenes.eval.detection.data_classes import DetectionBox

    plain = json.loads(results_file(tmp_path / "plain.json", backend).read_text())["results"]
    rng = np.random.default_rng(5)
    (scene,) = backend.scenes
    results = {}
    for token, ego in zip(scene.sample_tokens, scene.ego_xy, strict=True):
        angle = rng.uniform(-np.pi, np.pi, 50)
        ring = [
            {
                **plain[token][0],
                "translation": [ego[0] + 50 * np.cos(a), ego[1] + 50 * np.sin(a), 1.0],
                "detection_score": 0.9,
            }
            for a in angle
        ]
        results[token] = plain[token] + ring
    path = tmp_path / "ring.json"
    path.write_text(json.dumps({"meta": {"use_lidar": True}, "results": results}))
    pred, _ = load_prediction(str(path), 500, DetectionBox, verbose=False)
    kept = filter_eval_boxes(
        backend.nusc, add_center_dist(backend.nusc, pred), backend.class_range, verbose=False
    )
    ring_kept = len(kept.all) - sum(len(v) for v in plain.values())
    assert 0 < ring_kept < 50 * scene.frames  # the circle splits: the case is sharp
    ours = backend.evaluate(Configuration("bevfusion", 0, "linear"), {"bevfusion": path})
    assert ours.vehicle_nds == pytest.approx(devkit_vehicle_nds(backend, path), abs=1e-9)
