"""What the policy sees: the ego and its six surrounding vehicles, from boxes in the ego frame.

The same function reads the perceived boxes (the observation) and the ground-truth boxes
(reward and metrics), so perception errors are the only difference between the two.

Slots, in this order: front and rear vehicle in the left lane, the own lane and the right
lane. Per slot: the bumper-to-bumper gap over the sensor range (+ ahead, - behind; a missing
vehicle is +1 ahead, -1 behind), the speed relative to the ego over 10 m/s (0 when missing)
and the vehicle's lateral offset from the ego's lane centre over the lane width (the slot's
lane, -1/0/+1, when missing). Ego: speed over the limit, acceleration over 3 m/s^2, lateral
offset from its lane centre over half a lane, lateral speed over 2 m/s, whether a lane
exists on the left and on the right, and the speed limit over 30 m/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

SLOTS = ("left_front", "left_rear", "own_front", "own_rear", "right_front", "right_rear")
SLOT_LANE = (1, 1, 0, 0, -1, -1)  # lanes relative to the ego's, + = left
SLOT_AHEAD = (True, False, True, False, True, False)
EGO_FEATURES = (
    "speed",
    "accel",
    "lateral_offset",
    "lateral_speed",
    "left_lane",
    "right_lane",
    "speed_limit",
)
LATERAL_SPEED_SCALE_MPS = 2.0
SPEED_LIMIT_SCALE_MPS = 30.0
VEHICLE_FEATURES = ("gap", "relative_speed", "lateral")
OBSERVATION_SIZE = len(EGO_FEATURES) + len(SLOTS) * len(VEHICLE_FEATURES)
RELATIVE_SPEED_SCALE_MPS = 10.0
ACCEL_SCALE_MPS2 = 3.0


@dataclass
class Surroundings:
    """The nearest vehicle of each slot (index -1 when the slot is empty)."""

    index: NDArray  # (6,) row into the boxes, or -1
    gap_m: NDArray  # (6,) bumper-to-bumper, + ahead, - behind; inf / -inf when empty
    relative_speed_mps: NDArray  # (6,) other minus ego along the ego's axis; 0 when empty
    lateral_m: NDArray  # (6,) other's offset from the ego's lane centre (+ = left)


def surroundings(
    xy: NDArray,
    length_m: NDArray,
    velocity_x_mps: NDArray,
    ego_speed_mps: float,
    ego_length_m: float,
    ego_lateral_offset_m: float,
    lane_width_m: float,
) -> Surroundings:
    """The six slots from boxes (ego frame: x forward, y left) of one frame."""
    as_float = np.ascontiguousarray
    return Surroundings(
        *_slots(
            as_float(xy[:, 0], dtype=np.float64),
            as_float(xy[:, 1], dtype=np.float64),
            as_float(length_m, dtype=np.float64),
            as_float(velocity_x_mps, dtype=np.float64),
            float(ego_speed_mps),
            float(ego_length_m),
            float(ego_lateral_offset_m),
            float(lane_width_m),
        )
    )


_SLOT_LANE, _SLOT_AHEAD = np.array(SLOT_LANE, dtype=float), np.array(SLOT_AHEAD)  # for numba


@numba.njit(cache=True)
def _slots(x, y, length, velocity_x, ego_speed, ego_length, ego_lateral_offset, lane_width):
    """Each box's slot (lane +1 / 0 / -1 x ahead / behind); the nearest along x wins it
    (the first box of a tie). A compiled loop: it runs twice a decision on a few boxes."""
    index = np.full(6, -1)
    for i in range(len(x)):
        lane = np.rint((y[i] + ego_lateral_offset) / lane_width)
        if abs(lane) > 1:
            continue
        slot = int((1 - lane) * 2) + (0 if x[i] >= 0.0 else 1)
        if index[slot] < 0 or abs(x[i]) < abs(x[index[slot]]):
            index[slot] = i
    gap, relative, lateral = np.empty(6), np.zeros(6), np.empty(6)
    for slot in range(6):
        ahead = _SLOT_AHEAD[slot]
        lateral[slot] = _SLOT_LANE[slot] * lane_width
        gap[slot] = np.inf if ahead else -np.inf
        i = index[slot]
        if i < 0:
            continue
        if ahead:  # bumper to bumper, + ahead, - behind
            gap[slot] = x[i] - length[i] / 2.0 - ego_length / 2.0
        else:
            gap[slot] = x[i] + length[i] / 2.0 + ego_length / 2.0
        relative[slot] = velocity_x[i] - ego_speed
        lateral[slot] = y[i] + ego_lateral_offset
    return index, gap, relative, lateral


def observation_vector(
    slots: Surroundings,
    ego_speed_mps: float,
    ego_accel_mps2: float,
    ego_lateral_offset_m: float,
    ego_lateral_speed_mps: float,
    speed_limit_mps: float,
    lane: int,
    lanes: int,
    lane_width_m: float,
    range_m: float,
) -> NDArray:
    """The flat float32 observation (layout in the module docstring)."""
    ego = [
        ego_speed_mps / speed_limit_mps,
        ego_accel_mps2 / ACCEL_SCALE_MPS2,
        ego_lateral_offset_m / (lane_width_m / 2.0),
        ego_lateral_speed_mps / LATERAL_SPEED_SCALE_MPS,
        float(lane + 1 < lanes),
        float(lane > 0),
        speed_limit_mps / SPEED_LIMIT_SCALE_MPS,
    ]
    # np.minimum(np.maximum(...)): np.clip's numbers without its Python-level dispatch
    gap = np.minimum(np.maximum(slots.gap_m / range_m, -1.0), 1.0)
    vehicles = np.column_stack(
        [gap, slots.relative_speed_mps / RELATIVE_SPEED_SCALE_MPS, slots.lateral_m / lane_width_m]
    )
    values = np.concatenate([ego, vehicles.ravel()])
    return np.minimum(np.maximum(values, -5.0), 5.0).astype(np.float32)


def front_ttc_s(
    xy: NDArray,
    length_m: NDArray,
    width_m: NDArray,
    velocity_x_mps: NDArray,
    ego_speed_mps: float,
    ego_length_m: float,
    ego_width_m: float,
) -> float:
    """Time to collision with the nearest vehicle ahead that overlaps the ego's path.

    TTC = gap / closing speed when the ego is closing in, inf otherwise (Zhu et al. 2020).
    Overlap is lateral (|y| below the half widths), so a vehicle the ego is changing lanes
    towards counts as soon as their paths overlap.
    """
    overlap = np.abs(xy[:, 1]) < (width_m + ego_width_m) / 2.0
    ahead = overlap & (xy[:, 0] > 0.0)
    if not ahead.any():
        return float("inf")
    rows = np.flatnonzero(ahead)
    nearest = rows[np.argmin(xy[rows, 0])]
    gap = max(0.0, xy[nearest, 0] - length_m[nearest] / 2.0 - ego_length_m / 2.0)
    closing = ego_speed_mps - velocity_x_mps[nearest]
    if closing <= 1e-6:
        return float("inf")
    return gap / closing
