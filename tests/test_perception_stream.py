"""Perception run online (closed loop) has the whole-clip emulator's statistics."""

from __future__ import annotations

import numpy as np
import pytest

from enead.config import VehicleEnergyParams, compose_groups
from enead.perception.configuration import Configuration, fill_linear, key_frames
from enead.perception.emulator import emulate, ground_truth
from enead.perception.nds import Boxes, vehicle_metrics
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
