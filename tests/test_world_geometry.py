"""Ego-frame boxes and occlusion on hand-made scenes with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from enead.world.geometry import box_corners, occlusion, to_ego_frame

from . import reference_numpy

CAR = (4.6, 1.95, 1.72)  # l, w, h
BUS = (11.2, 2.94, 3.47)
SENSOR = 1.84


def scene(*boxes):
    """boxes: (x, y, yaw, (l, w, h)) -> occlusion of each, sensor at the origin."""
    centre = np.array([[x, y] for x, y, _, _ in boxes])
    yaw = np.array([b[2] for b in boxes])
    size = np.array([b[3] for b in boxes], dtype=float)
    return occlusion(np.array([0, len(boxes)]), centre, yaw, size, SENSOR, 64)


def test_nothing_in_between_means_fully_visible():
    assert scene((20.0, 0.0, 0.0, CAR), (20.0, 7.5, 0.0, CAR)).tolist() == [0.0, 0.0]


def test_a_car_behind_a_car_is_hidden_up_to_the_sight_line_over_the_roof():
    hidden = scene((10.0, 0.0, 0.0, CAR), (20.0, 0.0, 0.0, CAR))
    assert hidden[0] == 0.0
    # the sight line over the near roof (1.72 m, nearest point 7.7 m away) from 1.84 m passes
    # at 1.84 + (1.72 - 1.84) * 20 / 7.7 = 1.53 m at 20 m: 1.53 / 1.72 of the car is hidden
    expected = (SENSOR + (CAR[2] - SENSOR) * 20.0 / 7.7) / CAR[2]
    assert hidden[1] == pytest.approx(expected, abs=0.02)


def test_a_bus_hides_a_car_behind_it_entirely_but_not_the_reverse():
    hidden = scene((12.0, 0.0, 0.0, BUS), (30.0, 0.0, 0.0, CAR))
    assert hidden.tolist() == pytest.approx([0.0, 1.0])
    hidden = scene((10.0, 0.0, 0.0, CAR), (25.0, 0.0, 0.0, BUS))
    assert 0.0 < hidden[1] < 0.6  # its upper half stands above the car


def test_partial_overlap_hides_part_of_the_silhouette():
    # the bus spans bearings up to atan(1.47 / 4.4) = 18.5 deg; the car 13.9 to 19.9 deg
    hidden = scene((10.0, 0.0, 0.0, BUS), (30.0, 9.0, 0.0, CAR))
    assert hidden[1] == pytest.approx((18.48 - 13.92) / (19.85 - 13.92), abs=0.05)


def test_only_boxes_of_the_same_frame_hide_each_other():
    centre = np.array([[10.0, 0.0], [20.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    size = np.array([BUS, CAR, BUS, CAR], dtype=float)
    one_frame = occlusion(np.array([0, 4]), centre, np.zeros(4), size, SENSOR)
    assert one_frame[1] == one_frame[3] == 1.0
    apart = occlusion(np.array([0, 1, 2, 3, 4]), centre, np.zeros(4), size, SENSOR)
    assert apart.tolist() == [0.0, 0.0, 0.0, 0.0]


def test_compiled_loops_give_the_numpy_formulation_they_replaced():
    """The occlusion sweep and the ego-frame transform (compiled) against the numpy code
    they replaced (tests/reference_numpy.py), on random frames of up to 30 boxes."""
    from enead.world.config import SensorConfig

    sensor, rng = SensorConfig(), np.random.default_rng(1)
    for _ in range(200):
        counts = rng.integers(0, 30, rng.integers(1, 5))
        n = int(counts.sum())
        centre = np.column_stack([rng.uniform(-60, 60, n), rng.uniform(-10, 10, n)])
        yaw = rng.normal(0.0, 0.3, n)
        size = np.column_stack(
            [rng.uniform(4, 12, n), rng.uniform(1.8, 3, n), rng.uniform(1.4, 3.6, n)]
        )
        starts = np.concatenate([[0], np.cumsum(counts)])
        frame_of = np.repeat(np.arange(len(counts)), counts)
        compiled = occlusion(starts, centre, yaw, size, sensor.height_m, sensor.occlusion_rays)
        expected = reference_numpy.clip_occlusion(frame_of, len(counts), centre, yaw, size, sensor)
        np.testing.assert_allclose(compiled, expected if n else np.zeros(0), rtol=0, atol=1e-9)
        ego_xy, heading = rng.normal(0, 100, 2), rng.uniform(-np.pi, np.pi)
        speed, lateral = rng.uniform(0, 30, n), rng.normal(0, 0.3, n)
        arguments = (ego_xy, heading, centre, yaw, size[:, 0], speed, lateral)
        for ours, theirs in zip(
            to_ego_frame(*arguments), reference_numpy.to_ego_frame(*arguments), strict=True
        ):
            np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)


def test_ego_frame_of_a_vehicle_ahead_and_to_the_left():
    # ego at (100, 50) heading north (+y); a vehicle 20 m ahead, 3.75 m to the left, same heading
    heading = math.pi / 2
    front = np.array([[100.0 - 3.75, 50.0 + 20.0 + 2.3]])  # its front bumper
    centre, yaw, velocity = to_ego_frame(
        np.array([100.0, 50.0]),
        heading,
        front,
        np.array([heading]),
        np.array([4.6]),
        np.array([25.0]),
        np.array([0.5]),
    )
    np.testing.assert_allclose(centre, [[20.0, 3.75]], atol=1e-9)
    np.testing.assert_allclose(yaw, [0.0], atol=1e-12)
    np.testing.assert_allclose(velocity, [[25.0, 0.5]], atol=1e-9)  # own velocity, ego axes


def test_box_corners():
    corners = box_corners(
        np.array([[0.0, 0.0]]), np.array([math.pi / 2]), np.array([4.0]), np.array([2.0])
    )[0]
    np.testing.assert_allclose(
        sorted(map(tuple, corners.round(9))),
        sorted([(-1, 2), (1, 2), (1, -2), (-1, -2)]),
        atol=1e-9,
    )


def test_a_one_frame_snapshot_equals_that_frame_of_a_many_frame_clip():
    """The closed loop's one-frame fast path (no concatenation, no padding) gives exactly
    the boxes and occlusion the general many-frame assembly gives for the same frame."""
    from enead.world.clip import _assemble, ego_row, snapshot
    from enead.world.config import SensorConfig
    from enead.world.sim import EgoState, Neighbours

    rng = np.random.default_rng(0)

    def traffic(n):
        return Neighbours(
            np.arange(n, dtype=np.int64),
            rng.integers(0, 3, n).astype(np.int8),
            np.column_stack(
                [rng.uniform(4, 12, n), rng.uniform(1.8, 2.9, n), rng.uniform(1.5, 3.5, n)]
            ),
            np.column_stack([rng.uniform(-60, 60, n), rng.uniform(-8, 8, n)]),
            rng.normal(0.0, 0.05, n),
            rng.uniform(20, 30, n),
            rng.normal(0.0, 0.2, n),
        )

    sensor = SensorConfig()
    ego = EgoState((1.0, 0.5), 0.02, 25.0, 0.1, 1, 0.2, 300.0)
    frames = [traffic(18), traffic(25)]  # the second frame has more boxes: padding in the clip
    rows = np.asarray([ego_row(0.05 * i, ego) for i in range(2)], dtype=np.float64)
    clip = _assemble(sensor, rows, frames, np.zeros(0), np.zeros(2))
    alone = snapshot(sensor, 0.0, ego, frames[0])
    first = slice(clip.frame_box_start[0], clip.frame_box_start[1])
    assert len(alone.box_track) > 5 and alone.box_occlusion.max() > 0.0  # a real test scene
    for name in ("box_center", "box_size_wlh", "box_yaw_rad", "box_velocity", "box_occlusion"):
        np.testing.assert_array_equal(getattr(alone, name), getattr(clip, name)[first], name)
    np.testing.assert_array_equal(alone.box_track, clip.box_track[first])


@pytest.mark.parametrize("with_occlusion", [True, False])
def test_the_one_frame_snapshot_gives_the_clip_assembly_bit_for_bit(with_occlusion):
    """The closed loop's one-pass snapshot (enead.world.geometry.one_frame_boxes) against the
    general assembly that records clips (enead.world.clip._assemble) on one frame: every
    field equal bit for bit, on random neighbours (some beyond the sensor's range, none at
    all now and then)."""
    from dataclasses import fields

    from enead.world.clip import _assemble, ego_row, snapshot
    from enead.world.config import SensorConfig
    from enead.world.sim import EgoState, Neighbours

    sensor, rng = SensorConfig(), np.random.default_rng(4)
    kept_total = seen_total = hidden_total = 0
    for _ in range(300):
        n = int(rng.integers(0, 30))
        ego = EgoState(
            tuple(rng.normal(0, 300, 2)), rng.uniform(-np.pi, np.pi), 22.0, 0.3, 1, 0.1, 400.0
        )
        neighbours = Neighbours(
            rng.permutation(100)[:n].astype(np.int64),
            rng.integers(0, 3, n).astype(np.int8),
            np.column_stack(
                [rng.uniform(4, 12, n), rng.uniform(1.8, 3, n), rng.uniform(1.4, 3.6, n)]
            ),
            np.asarray(ego.xy) + rng.uniform(-70, 70, (n, 2)),
            ego.heading_rad + rng.normal(0, 0.1, n),
            rng.uniform(0, 30, n),
            rng.normal(0, 0.3, n),
        )
        ours = snapshot(sensor, 1.5, ego, neighbours, with_occlusion=with_occlusion)
        row = np.asarray([ego_row(1.5, ego)], dtype=np.float64)
        theirs = _assemble(
            sensor, row, [neighbours], np.zeros(0), np.zeros(2), with_occlusion=with_occlusion
        )
        for field in fields(theirs):
            a, b = getattr(ours, field.name), getattr(theirs, field.name)
            assert a.dtype == b.dtype and a.shape == b.shape, field.name
            np.testing.assert_array_equal(a, b, err_msg=field.name)
        kept_total, seen_total = kept_total + ours.boxes, seen_total + n
        hidden_total += int((ours.box_occlusion > 0).sum())
    # the comparison saw boxes in range, others left out, and (with occlusion) hidden ones
    assert 1000 < kept_total < seen_total and (hidden_total > 100) == with_occlusion
