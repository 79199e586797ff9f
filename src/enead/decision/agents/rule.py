"""The rule-based driver: IDM car following with MOBIL lane changes, on the observation.

It reads the same perceived observation as the learning agents (so it drives on perturbed
states too), serves as the warm-up driver that fills the replay buffer first, and is
reported as a baseline. IDM (Treiber et al. 2000): a = a_max (1 - (v / v0)^4 - (s* / s)^2),
s* = s0 + v T + v dv / (2 sqrt(a_max b)). MOBIL (Kesting et al. 2007): change lanes when
the ego's gain plus politeness times the new follower's change beats a threshold, and
neither the new follower nor the ego would have to brake harder than ``safe_decel_mps2``
(a vehicle alongside leaves no gap).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from enead.config.schemas import spec
from enead.decision.observation import (
    EGO_FEATURES,
    RELATIVE_SPEED_SCALE_MPS,
    SLOT_AHEAD,
    SLOTS,
    SPEED_LIMIT_SCALE_MPS,
    VEHICLE_FEATURES,
)
from enead.world.sim import EGO_SIZE_M


@dataclass
class RuleSettings:
    time_headway_s: float = spec(1.5, help="IDM T", unit="s", exclusive_min=0.0)
    min_gap_m: float = spec(2.0, help="IDM s0", unit="m", min=0.0)
    max_accel_mps2: float = spec(1.5, help="IDM a", unit="m/s^2", exclusive_min=0.0)
    comfort_decel_mps2: float = spec(2.0, help="IDM b", unit="m/s^2", exclusive_min=0.0)
    politeness: float = spec(0.3, help="MOBIL p", min=0.0, max=1.0)
    threshold_mps2: float = spec(0.2, help="MOBIL a_th", unit="m/s^2", min=0.0)
    keep_right_mps2: float = spec(0.1, help="MOBIL bias towards the right lane", min=0.0)
    safe_decel_mps2: float = spec(4.0, help="MOBIL b_safe", unit="m/s^2", exclusive_min=0.0)


def desired_gap_m(v, leader_speed, s):
    """IDM's desired gap s* = s0 + max(0, v T + v dv / (2 sqrt(a b))) (numpy); ``s`` has
    min_gap_m, time_headway_s, max_accel_mps2 and comfort_decel_mps2 (the rule driver's
    or the shield's settings)."""
    return s.min_gap_m + np.maximum(
        0.0,
        v * s.time_headway_s
        + v * (v - leader_speed) / (2.0 * math.sqrt(s.max_accel_mps2 * s.comfort_decel_mps2)),
    )


def perceived_traffic(observation, range_m: float):
    """(v, v0, gap, speed) read from observations (numpy, any leading batch shape): the
    ego's speed and speed limit, and per slot (last axis, SLOTS order) the bumper gap in
    metres (inf for an empty slot, 0 for a vehicle alongside: bumpers overlapping, a front
    slot's gap below 0 or a rear slot's above 0) and the vehicle's speed."""
    obs = np.asarray(observation, dtype=np.float64)
    ego = len(EGO_FEATURES)
    v0 = obs[..., EGO_FEATURES.index("speed_limit")] * SPEED_LIMIT_SCALE_MPS
    v = obs[..., 0] * v0
    cars = obs[..., ego:].reshape(obs.shape[:-1] + (len(SLOTS), len(VEHICLE_FEATURES)))
    normalised_gap = cars[..., 0]
    overlapping = np.where(SLOT_AHEAD, normalised_gap < 0.0, normalised_gap > 0.0)
    gap = np.where(
        np.abs(normalised_gap) >= 1.0,
        np.inf,
        np.where(overlapping, 0.0, np.abs(normalised_gap) * range_m),
    )
    speed = v[..., None] + cars[..., 1] * RELATIVE_SPEED_SCALE_MPS
    return v, v0, gap, speed


class RuleDriver(nn.Module):
    """IDM + MOBIL as a policy: (observation, action_mask) -> (lane, params)."""

    def __init__(
        self, settings: RuleSettings, range_m: float, accel_scale_mps2: float, params: int = 2
    ) -> None:
        super().__init__()
        self.settings, self.range_m, self.accel_scale = settings, range_m, accel_scale_mps2
        self.params = params

    def idm(self, v, v0, gap, leader_speed):
        """IDM acceleration; ``gap`` inf (no leader) gives the free-road term (numpy)."""
        s = self.settings
        v, v0, gap, leader_speed = (
            np.asarray(x, dtype=np.float64) for x in (v, v0, gap, leader_speed)
        )
        free = 1.0 - (v / np.maximum(v0, 0.1)) ** 4
        wanted = desired_gap_m(v, leader_speed, s)
        with np.errstate(invalid="ignore"):
            interaction = np.where(np.isinf(gap), 0.0, (wanted / np.maximum(gap, 0.1)) ** 2)
        return s.max_accel_mps2 * (free - interaction)

    @torch.no_grad()
    def forward(self, observation: torch.Tensor, action_mask: torch.Tensor):
        # numpy inside: a policy step is a few dozen scalar operations, where torch's
        # per-operation overhead would dominate
        mask = np.asarray(action_mask).astype(bool)
        v, v0, gap, speed = perceived_traffic(observation, self.range_m)
        slot = {name: i for i, name in enumerate(SLOTS)}

        def follow(side):  # the ego's acceleration behind the front vehicle of a lane
            i = slot[f"{side}_front"]
            return self.idm(v, v0, gap[..., i], speed[..., i])

        own = follow("own")
        s = self.settings
        best_gain = np.full(v.shape, -np.inf)
        lane = np.ones(v.shape, dtype=np.int64)  # keep
        ego_length = EGO_SIZE_M[0]
        accel = {1: own}
        for choice, side, bias in ((0, "left", 0.0), (2, "right", s.keep_right_mps2)):
            front, rear = slot[f"{side}_front"], slot[f"{side}_rear"]
            new = accel[choice] = follow(side)
            follower_speed = speed[..., rear]
            follower_new = self.idm(follower_speed, v0, gap[..., rear], v)
            behind_front = gap[..., rear] + ego_length + gap[..., front]
            follower_old = self.idm(follower_speed, v0, behind_front, speed[..., front])
            gain = new - own + s.politeness * (follower_new - follower_old) + bias
            # safe for the new follower (MOBIL) and for the ego itself (highway-env's MOBIL
            # checks the ego's own braking too): without the latter, a lane where the ego
            # must brake hard wins whenever the own lane looks worse (a phantom close ahead)
            safe = (follower_new > -s.safe_decel_mps2) & (new > -s.safe_decel_mps2)
            better = mask[..., choice] & safe & (gain > s.threshold_mps2) & (gain > best_gain)
            lane = np.where(better, choice, lane)
            best_gain = np.where(better, gain, best_gain)
        chosen = np.choose(lane, [accel[0], accel[1], accel[2]])
        command = np.clip(chosen / self.accel_scale, -1.0, 1.0)
        params = np.zeros(v.shape + (3, self.params), dtype=np.float32)
        params[..., 1] = command[..., None]  # velocity change, in every choice's slot
        # steering stays 0: the target lane's centre
        return torch.as_tensor(lane), torch.as_tensor(params)
