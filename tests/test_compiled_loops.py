"""The compiled (numba) per-frame loops against the numpy code they replaced.

tests/reference_numpy.py holds that code as it was; each test feeds both the same random
inputs, in the shapes the closed loop gives (a few to a few dozen boxes a frame, empty
frames included), and asks for the same numbers to 1e-9 and the same discrete outcomes
(which boxes are detected, which tracks continue, which vehicle fills a slot). The
geometry's loops (occlusion, ego frame) are checked in test_world_geometry.py; the streaming
emulator's compiled frame step draws its own random numbers, so its test also checks that both
leave the generator in the same state.
"""

from __future__ import annotations

import numpy as np
import pytest

from enead.decision.observation import surroundings
from enead.perception.emulator import EmulatorParams, _Draws, _observe
from enead.perception.nds import BOX_FIELDS, Boxes
from enead.perception.streaming import StreamingEmulator
from enead.perception.tracking import ObjectTracker, TrackingSettings, to_ego
from enead.world.clip import Clip

from . import reference_numpy

ATOL = 1e-9


def random_boxes(rng: np.random.Generator, n: int, with_score: bool = True) -> Boxes:
    return Boxes(
        np.zeros(n, dtype=int),
        np.column_stack([rng.uniform(-60, 60, n), rng.uniform(-9, 9, n), rng.uniform(0.7, 1.8, n)]),
        np.column_stack([rng.uniform(1.8, 3, n), rng.uniform(4, 12, n), rng.uniform(1.4, 3.6, n)]),
        rng.uniform(-np.pi, np.pi, n),
        rng.normal(20, 5, (n, 2)),
        rng.integers(0, 3, n),
        rng.integers(1, 3, n),
        rng.random(n) if with_score else None,
    )


def assert_same_boxes(ours: Boxes, theirs: Boxes) -> None:
    assert len(ours) == len(theirs)
    for name in BOX_FIELDS:
        a, b = getattr(ours, name), getattr(theirs, name)
        if np.asarray(b).dtype.kind == "f":
            np.testing.assert_allclose(a, b, rtol=0, atol=ATOL, err_msg=name)
        else:
            np.testing.assert_array_equal(a, b, err_msg=name)


@pytest.mark.parametrize("effect", [(0.0, 1.0, 1.0), (-1.3, 1.7, 2.0)])  # clear; a bad night
def test_error_model_gives_the_numpy_detections(effect):
    params = EmulatorParams()
    rng = np.random.default_rng(3)
    detected_total = 0
    for _ in range(300):
        n = int(rng.integers(0, 40))
        gt = random_boxes(rng, n, with_score=False)
        occlusion = np.clip(rng.normal(0.3, 0.4, n), 0, 0.998)
        draws = _Draws(
            rng.standard_normal(n),
            rng.standard_normal((9, n)),
            score_noise=rng.standard_normal(n),
            flip=rng.random(n),
            wrong=rng.random(n),
        )
        ours, our_mask = _observe(gt, occlusion, draws, params, effect)
        theirs, their_mask = reference_numpy.observe(gt, occlusion, draws, params, effect)
        np.testing.assert_array_equal(our_mask, their_mask)
        assert_same_boxes(ours, theirs)
        detected_total += int(our_mask.sum())
    assert detected_total > 1000  # the comparison saw detections, flips and wrong attributes


@pytest.mark.parametrize("coast_s", [0.0, 0.3, 1.0])
def test_tracker_gives_the_numpy_tracks(coast_s):
    """Vehicles at constant velocity, missed at random and all at once now and then; the
    ego turns, so the frame transforms matter."""
    settings = TrackingSettings(coast_s=coast_s)
    ours, theirs = ObjectTracker(settings), reference_numpy.ObjectTracker(settings)
    rng = np.random.default_rng(5)
    world = random_boxes(rng, 25)
    world.velocity[:, 1] = rng.normal(0, 0.3, 25)
    start_xy = world.translation[:, :2].copy()
    ego_xy, heading, coasted = np.zeros(2), 0.0, 0
    for frame in range(400):
        time_s = 0.05 * frame
        heading += rng.normal(0, 0.01)
        ego_xy = ego_xy + 0.05 * 22.0 * np.array([np.cos(heading), np.sin(heading)])
        xy, velocity = to_ego(start_xy + world.velocity * time_s, world.velocity, ego_xy, heading)
        seen = world.select(rng.random(len(world)) < (0.0 if frame % 50 == 49 else 0.7))
        seen.translation = seen.translation.copy()
        rows = np.flatnonzero(np.isin(world.score, seen.score))
        seen.translation[:, :2], seen.velocity = xy[rows], velocity[rows]
        out = ours.update(seen, time_s, ego_xy, heading)
        assert_same_boxes(out, theirs.update(seen, time_s, ego_xy, heading))
        coasted += len(out) - len(seen)
    assert (coasted > 100) == (coast_s > 0)  # tracks coasted, and only where they may


def test_slots_give_the_numpy_surroundings():
    rng = np.random.default_rng(7)
    for _ in range(500):
        n = int(rng.integers(0, 30))
        xy = np.column_stack([rng.uniform(-80, 80, n), rng.uniform(-9, 9, n)])
        if n > 3:  # ties along x: the first box wins in both
            xy[1, 0] = -xy[0, 0]
            xy[3] = xy[2]
        length = rng.uniform(4, 12, n).astype(np.float32)  # the truth's lengths are float32
        arguments = (xy, length, rng.normal(20, 5, n), 22.0, 4.6, rng.normal(0, 0.4), 3.2)
        ours, theirs = surroundings(*arguments), reference_numpy.surroundings(*arguments)
        np.testing.assert_array_equal(ours.index, theirs.index)
        for name in ("gap_m", "relative_speed_mps", "lateral_m"):
            np.testing.assert_allclose(getattr(ours, name), getattr(theirs, name), atol=ATOL)


def random_frame(rng: np.random.Generator, tracks: np.ndarray) -> Clip:
    """A one-frame clip of the given tracks, float32 as the closed loop's snapshots are; some
    boxes fully hidden (the devkit drops them), some standing still."""
    n = len(tracks)
    velocity = rng.normal(15, 10, (n, 2)) * (rng.random((n, 1)) < 0.8)
    occlusion = np.where(rng.random(n) < 0.1, 1.0, np.clip(rng.normal(0.3, 0.4, n), 0, 0.99))
    f32 = np.float32
    return Clip(
        time_s=np.zeros(1),
        ego_xy=np.zeros((1, 2)),
        ego_heading_rad=np.zeros(1),
        ego_speed_mps=np.full(1, 20.0),
        ego_accel_mps2=np.zeros(1),
        ego_lane=np.ones(1, dtype=np.int8),
        ego_lateral_offset_m=np.zeros(1),
        ego_road_position_m=np.zeros(1),
        frame_box_start=np.array([0, n], dtype=np.int64),
        box_center=random_boxes(rng, n).translation.astype(f32),
        box_size_wlh=np.column_stack(
            [rng.uniform(1.8, 3, n), rng.uniform(4, 12, n), rng.uniform(1.4, 3.6, n)]
        ).astype(f32),
        box_yaw_rad=rng.uniform(-np.pi, np.pi, n).astype(f32),
        box_velocity=velocity.astype(f32),
        box_class=rng.integers(0, 3, n).astype(np.int8),
        box_track=tracks.astype(np.int64),
        box_distance_m=rng.uniform(0, 50, n).astype(f32),
        box_occlusion=occlusion.astype(f32),
        density_measured=np.zeros(0, dtype=f32),
        ego_battery_wh=np.zeros(2),
    )


@pytest.mark.parametrize("ghost_rate", [0.5, 6.0])  # the calibrated rate; many births and deaths
def test_streaming_emulator_gives_the_numpy_detections(ghost_rate):
    """The compiled frame step against the numpy one over 600 frames: tracks come, go and
    return, key frames skip 0-3 frames, ghosts are born and die; the same detections (to
    1e-9, the discrete outcomes exactly) from the same random stream, which both leave in
    the same state."""
    params = EmulatorParams()
    params.false_positives.rate_per_frame = ghost_rate
    ours_rng, theirs_rng = np.random.default_rng(11), np.random.default_rng(11)
    ours = StreamingEmulator(params, "fog", 2, ours_rng)
    theirs = reference_numpy.StreamingEmulator(params, "fog", 2, theirs_rng)
    scene = np.random.default_rng(12)
    present = np.arange(12)
    rows = ghosts = 0
    for _ in range(600):
        if scene.random() < 0.2:  # a vehicle leaves, one returns or a new one comes
            pool = np.union1d(present, scene.integers(0, 40, 3))
            present = scene.choice(pool, min(len(pool), int(scene.integers(0, 25))), False)
        frame = random_frame(scene, scene.permutation(present))
        elapsed = int(scene.integers(1, 5))
        out, expected = ours.step(frame, elapsed), theirs.step(frame, elapsed)
        assert_same_boxes(out, expected)
        rows += len(out)
        ghosts += int((out.score < 0.3).sum())
    assert ours_rng.bit_generator.state == theirs_rng.bit_generator.state
    assert rows > 3000 and ghosts > 100  # detections and ghosts were compared
