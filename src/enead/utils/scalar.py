"""Scalar arithmetic for the per-frame paths, where numpy's per-call cost exceeds the work."""

from __future__ import annotations

import math


def clamp(value: float, low: float, high: float) -> float:
    """``np.clip(value, low, high)`` for one number (the same result, NaN included), without
    numpy's dispatch: about 7 us a call, seven calls a decision step."""
    return min(max(value, low), high)


def heading_rad(sumo_angle_deg: float) -> float:
    """SUMO's navigation angle (0 = north, clockwise, degrees) as a mathematical heading;
    for one angle, the same number as ``np.deg2rad(90 - angle)`` (math.radians multiplies by
    the same pi / 180)."""
    return math.radians(90.0 - sumo_angle_deg)
