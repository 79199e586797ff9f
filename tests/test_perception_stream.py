"""Perception run online (closed loop) has the whole-clip emulator's statistics."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from enead.config import VehicleEnergyParams, compose_groups
from enead.perception.configuration import Configuration, fill_linear, key_frames
from enead.perception.emulator import emulate, ground_truth
from enead.perception.nds import Boxes, vehicle_metrics
from enead.perception.prediction import Predictor, TrajectoryNet
from enead.perception.stream import PerceptionStream
from enead.perception.streaming import StreamingEmulator
from enead.world.clip import record
from enead.world.scenario import ScenarioSpec
from enead.world.sim import HighwaySimulation

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def shared():
    return compose_groups("world", "perception", "device")[1]


@pytest.fixture(scope="module")
def clip(shared, tmp_path_factory):
    spec = ScenarioSpec(
        index=0,
        seed=3,
        lanes=3,
        speed_limit_mps=33.33,
        density_veh_per_km_lane=25.0,
        condition="fog",
        severity=2,
        duration_s=10.0,
    )
    with HighwaySimulation(
        shared["world"], spec, VehicleEnergyParams(), tmp_path_factory.mktemp("cache")
    ) as sim:
        return record(sim, 10.0)


def streamed(shared, clip, configuration, seed):
    stream = PerceptionStream(
        shared["perception"], configuration, "fog", 2, shared["device"], np.random.default_rng(seed)
    )
    frames = [stream.step(clip.at(f)) for f in range(clip.frames)]
    return Boxes.concat(frames, list(range(clip.frames))), stream


@pytest.mark.parametrize(("model", "skip"), [("sparsebev", 0), ("bevfusion", 4)])
def test_streamed_nds_matches_the_whole_clip_emulation(shared, clip, model, skip):
    zoo, gt = shared["perception"], ground_truth(clip)
    batch, online = [], []
    for seed in range(4):
        detections = emulate(clip, "fog", 2, zoo.model(model).emulator, np.random.default_rng(seed))
        mask, key_of_frame = key_frames(clip.frames, skip)
        key = detections.select(mask[detections.frame])
        filled = detections if skip == 0 else fill_linear(clip, key, key_of_frame)
        batch.append(vehicle_metrics(gt, filled, clip.frames).nds)
        boxes, _ = streamed(shared, clip, Configuration(model, skip, "linear"), 100 + seed)
        online.append(vehicle_metrics(gt, boxes, clip.frames).nds)
    # measured spread across seeds is about 0.02-0.03 NDS
    assert np.mean(online) == pytest.approx(np.mean(batch), abs=0.03)


def test_the_stream_runs_the_detector_on_key_frames_only(shared, clip):
    boxes, stream = streamed(shared, clip, Configuration("bevfusion", 4, "linear"), 0)
    runs = -(-clip.frames // 5)
    assert stream.runs == runs
    assert stream.flops == pytest.approx(runs * stream.flops_per_run)
    assert set(np.unique(boxes.frame)) <= set(range(clip.frames))


def test_misses_stay_correlated_over_the_skipped_frames(shared, clip):
    """AR(1) along a track: a miss is likelier right after a miss, less so across a gap."""
    params = shared["perception"].model("sparsebev").emulator

    def agreement(elapsed: int) -> float:  # share of consecutive calls with the same outcome
        emulator = StreamingEmulator(params, "fog", 2, np.random.default_rng(0))
        previous, same, changed = None, 0, 0
        for f in range(0, clip.frames, elapsed):
            frame = clip.at(f)
            detected = emulator.step(frame, elapsed=elapsed if f else 1)
            hits = {int(t) for t in frame.box_track}
            seen = {
                int(frame.box_track[i])
                for i in range(len(frame.box_track))
                if np.any(
                    np.hypot(*(detected.translation[:, :2] - frame.box_center[i, :2]).T) < 1.5
                )
            }
            state = {t: t in seen for t in hits}
            if previous is not None:
                for t, value in state.items():
                    if t in previous:
                        same += previous[t] == value
                        changed += previous[t] != value
            previous = state
        return same / max(1, same + changed)

    assert agreement(1) > agreement(10)


@pytest.mark.parametrize("skip", [1, 3])
def test_a_predicted_skipped_frame_is_the_whole_windows_fill_of_that_frame(shared, clip, skip):
    """The stream predicts each key frame's tracks once and fills one frame at a time; the
    evaluator fills every frame of the kept window at once (Predictor.fill). Frame by frame
    the stream must give that fill's last frame, bit for bit, and count the network's
    FLOPs once per key frame as its share of the window's."""
    torch.manual_seed(0)
    predictor = Predictor(TrajectoryNet(hidden=16))
    stream = PerceptionStream(
        shared["perception"],
        Configuration("bevfusion", skip, "prediction"),
        "fog",
        2,
        shared["device"],
        np.random.default_rng(4),
        predictor=predictor,
    )
    period, flops, predicted_frames = skip + 1, 0.0, 0
    for f in range(clip.frames):
        ours = stream.step(clip.at(f))
        key_index, latest = stream._keys[-1]
        flops += stream.flops_per_run if f % period == 0 else 0.0
        if f == key_index:
            continue
        first = stream._keys[0][0]
        poses = np.asarray(stream._poses)[-(f - first + 1) :]
        window = SimpleNamespace(
            time_s=poses[:, 0], ego_xy=poses[:, 1:3], ego_heading_rad=poses[:, 3]
        )
        key = Boxes.concat([b for _, b in stream._keys], [k - first for k, _ in stream._keys])
        key_of_frame = (np.arange(f - first + 1) // period) * period
        filled, extra = predictor.fill(window, key, key_of_frame, 0.05)
        theirs = filled.select(filled.frame == f - first)
        if f == key_index + 1 and len(key):
            flops += extra * len(latest) / len(key)
        predicted_frames += extra > 0
        assert len(ours) == len(theirs)
        for name in ("translation", "size_wlh", "yaw", "velocity", "class_id", "score"):
            np.testing.assert_array_equal(getattr(ours, name), getattr(theirs, name), name)
        assert stream.flops == flops
    assert predicted_frames > clip.frames // 4  # the network predicted most skipped frames
