"""The compiled (numba) per-frame loops against the numpy code they replaced.

tests/reference_numpy.py holds that code as it was; each test feeds both the same random
inputs, in the shapes the closed loop gives (a few to a few dozen boxes a frame, empty
frames included), and asks for the same numbers to 1e-9 and the same discrete outcomes
(which boxes are detected, which tracks continue, which vehicle fills a slot). The
geometry's loops (occlusion, ego frame) are checked in test_world_geometry.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from enead.decision.observation import surroundings
from enead.perception.emulator import EmulatorParams, _Draws, _observe
from enead.perception.nds import BOX_FIELDS, Boxes
from enead.perception.tracking import ObjectTracker, TrackingSettings, to_ego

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
