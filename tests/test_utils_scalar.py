"""The per-frame scalar helpers give numpy's numbers exactly (they replace numpy calls in the
closed loop, whose trajectories must not change)."""

from __future__ import annotations

import math

import numpy as np

from enead.utils.scalar import clamp, heading_rad


def test_clamp_is_np_clip_for_one_number():
    values = np.random.default_rng(0).normal(0.0, 2.0, 20_000).tolist()
    values += [math.inf, -math.inf, -1.0, 1.0, 0.0, -0.0]
    for value in values:
        assert clamp(value, -1.0, 1.0) == np.clip(value, -1.0, 1.0)
    assert math.isnan(clamp(math.nan, -1.0, 1.0)) and np.isnan(np.clip(math.nan, -1.0, 1.0))


def test_heading_is_numpys_deg2rad_of_sumos_angle_bit_for_bit():
    angles = np.random.default_rng(1).uniform(-720.0, 720.0, 100_000)
    ours = np.array([heading_rad(a) for a in angles.tolist()])
    assert np.array_equal(ours, np.deg2rad(90.0 - angles))
    assert heading_rad(0.0) == math.pi / 2 and heading_rad(90.0) == 0.0  # north, east
