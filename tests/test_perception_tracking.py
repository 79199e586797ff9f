"""Object permanence: tracks coast through missed detections, and only that long."""

from __future__ import annotations

import numpy as np
import pytest

from enead.perception.nds import Boxes
from enead.perception.tracking import (
    ObjectTracker,
    TrackingSettings,
    mutual_nearest,
    to_ego,
    to_global,
)

STEP_S = 0.05


def ego_pose(frame: int) -> tuple[np.ndarray, float]:
    """An ego driving a curve at 20 m/s, so the frame transforms matter."""
    heading = 0.02 * frame
    return np.array([20.0 * STEP_S * frame, 0.5 * frame**1.5 * STEP_S]), heading


def seen_from_ego(frame: int, global_xy: np.ndarray, global_velocity: np.ndarray, classes) -> Boxes:
    ego_xy, heading = ego_pose(frame)
    xy, velocity = to_ego(global_xy, global_velocity, ego_xy, heading)
    n = len(xy)
    return Boxes(
        np.zeros(n, dtype=int),
        np.column_stack([xy, np.full(n, 0.8)]),
        np.tile([1.9, 4.6, 1.7], (n, 1)),
        np.zeros(n) - heading,
        velocity,
        np.asarray(classes, dtype=int),
        np.zeros(n, dtype=int),
        np.full(n, 0.8),
    )


def vehicles_at(frame: int) -> tuple[np.ndarray, np.ndarray]:
    """Two vehicles at constant velocity (global frame): one ahead, one in the next lane."""
    velocity = np.array([[15.0, 0.0], [25.0, 0.5]])
    start = np.array([[30.0, 0.0], [-10.0, 3.5]])
    return start + velocity * STEP_S * frame, velocity


def run(tracker: ObjectTracker, frames: int, missing) -> list[Boxes]:
    """The tracker's output per frame; ``missing(frame)`` -> mask of undetected vehicles."""
    out = []
    for frame in range(frames):
        xy, velocity = vehicles_at(frame)
        keep = ~missing(frame)
        boxes = seen_from_ego(frame, xy[keep], velocity[keep], np.array([0, 0])[keep])
        ego_xy, heading = ego_pose(frame)
        out.append(tracker.update(boxes, frame * STEP_S, ego_xy, heading))
    return out


def test_frame_transforms_round_trip():
    rng = np.random.default_rng(0)
    xy, velocity = rng.normal(size=(5, 2)) * 20, rng.normal(size=(5, 2)) * 5
    ego_xy, heading = np.array([100.0, -3.0]), 0.7
    back = to_global(*to_ego(xy, velocity, ego_xy, heading), ego_xy, heading)
    np.testing.assert_allclose(back[0], xy, atol=1e-9)
    np.testing.assert_allclose(back[1], velocity, atol=1e-9)


def test_mutual_nearest_links_only_pairs_that_choose_each_other():
    distance = np.array([[[1.0, 5.0, np.inf], [0.5, 2.0, np.inf], [np.inf, np.inf, np.inf]]])
    # previous 0 and 1 both prefer next 0; next 0 prefers previous 1; previous 2 has no link
    batch, previous, following = mutual_nearest(distance)
    assert list(zip(previous, following, strict=True)) == [(1, 0)]
    assert mutual_nearest(np.zeros((1, 0, 3)))[0].size == 0


def test_a_missed_vehicle_coasts_at_its_velocity_then_is_dropped():
    tracker = ObjectTracker(TrackingSettings(coast_s=1.0))
    # vehicle 0 is missed from frame 5 on: coasts 20 frames (1.0 s), gone at frame 26
    out = run(tracker, 30, lambda f: np.array([f >= 5, False]))
    for frame in range(30):
        expected = 2 if frame <= 24 else 1
        assert len(out[frame]) == expected, frame
    ego_xy, heading = ego_pose(20)
    xy, velocity = vehicles_at(20)
    truth_xy, truth_velocity = to_ego(xy, velocity, ego_xy, heading)
    coasted = out[20].translation[:, :2]
    nearest = int(np.argmin(np.linalg.norm(coasted - truth_xy[0], axis=1)))
    # constant-velocity motion: the coasted track is exactly where the vehicle is
    np.testing.assert_allclose(coasted[nearest], truth_xy[0], atol=1e-9)
    np.testing.assert_allclose(out[20].velocity[nearest], truth_velocity[0], atol=1e-9)


def test_a_returning_vehicle_continues_its_track_without_a_duplicate():
    tracker = ObjectTracker(TrackingSettings(coast_s=1.0))
    out = run(tracker, 40, lambda f: np.array([5 <= f < 15, 10 <= f < 12]))
    assert [len(boxes) for boxes in out] == [2] * 40


def test_no_tracking_shows_each_frame_as_it_is():
    tracker = ObjectTracker(TrackingSettings(coast_s=0.0))
    out = run(tracker, 10, lambda f: np.array([f % 2 == 1, False]))
    assert [len(boxes) for boxes in out] == [2, 1] * 5


def test_classes_do_not_link():
    tracker = ObjectTracker(TrackingSettings(coast_s=1.0))
    xy, velocity = vehicles_at(0)
    ego_xy, heading = ego_pose(0)
    tracker.update(seen_from_ego(0, xy[:1], velocity[:1], [0]), 0.0, ego_xy, heading)
    ego_xy, heading = ego_pose(1)
    xy, velocity = vehicles_at(1)
    # the same place one frame later, reported as a truck: a new track beside a coasting car
    out = tracker.update(seen_from_ego(1, xy[:1], velocity[:1], [1]), STEP_S, ego_xy, heading)
    assert sorted(out.class_id.tolist()) == [0, 1]


@pytest.mark.parametrize("coast_s", [-1.0, 11.0])
def test_bad_coast_time_is_named(coast_s):
    from enead.config import validate_node
    from enead.config.validate import ConfigError

    with pytest.raises(ConfigError, match="coast_s"):
        validate_node({"coast_s": coast_s}, TrackingSettings, "tracking")
