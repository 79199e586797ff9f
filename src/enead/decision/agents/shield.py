"""A safety shield any agent can drive under (beyond the paper; off in the paper's table).

It reads the same perceived observation as the policy, so it can only prevent what
perception shows, and it acts inside the action space (it does not brake harder than the
policy could). Two checks, after Treiber's IDM and Kesting's MOBIL (as the rule driver):

- **longitudinal**: the commanded acceleration is capped at IDM's interaction bound behind
  the vehicle ahead, a_cap = a_scale (1 - (s* / s)^2) with s* = s0 + v T + v dv / (2 sqrt(a b)):
  no cap on a free road (s >> s*), braking once the gap is below the desired one. During a
  lane change both the current and the target lane's leaders bound it;
- **lane change**: a change to the left or right is executed as keep when the target lane
  has a vehicle alongside, when the new follower or the ego would have to brake harder than
  ``safe_decel_mps2`` (MOBIL's safety criterion), or when, at today's speeds, a gap would
  shrink below ``min_gap_m`` within ``lane_change_s`` (the time a change takes).

Each check can be switched off (``longitudinal``, ``lane_change``) to measure what it buys.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch
from torch import nn

from enead.config.schemas import spec
from enead.decision.agents.rule import desired_gap_m, perceived_traffic
from enead.decision.observation import SLOTS

_SLOT = {name: i for i, name in enumerate(SLOTS)}
_SIDE = {0: "left", 2: "right"}  # lane decisions that change lanes
KEEP = 1
CHECKS = ("longitudinal", "lane_change")  # ShieldSettings' switches, one per check
OVERRODE = "shield_overrode"  # UnderShield's last output: where the shield changed the action


@dataclass
class ShieldSettings:
    time_headway_s: float = spec(1.0, help="IDM T of the acceleration cap", unit="s", min=0.0)
    min_gap_m: float = spec(2.0, help="IDM s0: the gap kept at standstill", unit="m", min=0.0)
    max_accel_mps2: float = spec(
        1.5, help="IDM a, in s*'s braking term", unit="m/s^2", exclusive_min=0.0
    )
    comfort_decel_mps2: float = spec(
        2.0, help="IDM b, in s*'s braking term", unit="m/s^2", exclusive_min=0.0
    )
    safe_decel_mps2: float = spec(
        2.0,
        help="a lane change may make the new follower or the ego brake at most this hard",
        unit="m/s^2",
        exclusive_min=0.0,
    )
    lane_change_s: float = spec(
        2.0, help="how long a lane change takes: gaps must last this long", unit="s", min=0.0
    )
    longitudinal: bool = spec(True, help="cap the commanded acceleration (IDM's bound)")
    lane_change: bool = spec(True, help="keep the lane where a change is unsafe (MOBIL's check)")

    @classmethod
    def with_checks(cls, checks) -> ShieldSettings:
        """The default settings with only ``checks`` (names of CHECKS) switched on."""
        return cls().only(checks)

    def only(self, checks) -> ShieldSettings:
        """These settings' thresholds with only ``checks`` (names of CHECKS) switched on."""
        return replace(self, **{check: check in checks for check in CHECKS})


def check_names(checks, key: str) -> None:
    """A clear error naming ``key`` where ``checks`` holds a name that is not a check."""
    unknown = [c for c in checks if c not in CHECKS]
    if unknown:
        raise ValueError(f"{key}: {unknown} not a check; allowed: {list(CHECKS)}")


class Shielded(nn.Module):
    """``policy`` under the shield: (observation, action_mask) -> the policy's outputs with
    the lane decision and the chosen slot's velocity change made safe (the other slots and
    any further outputs pass through)."""

    def __init__(
        self, policy: nn.Module, settings: ShieldSettings, range_m: float, accel_scale_mps2: float
    ) -> None:
        super().__init__()
        self.policy, self.settings = policy, settings
        self.range_m, self.accel_scale = range_m, accel_scale_mps2

    def accel_cap(self, v, gap, leader_speed):
        """IDM's interaction bound (m/s^2; +accel_scale on a free road), numpy."""
        wanted = desired_gap_m(v, leader_speed, self.settings)
        with np.errstate(invalid="ignore", divide="ignore"):
            interaction = np.where(np.isinf(gap), 0.0, (wanted / np.maximum(gap, 1e-3)) ** 2)
        return self.accel_scale * (1.0 - interaction)

    def lane_change_safe(self, side: str, v, gap, speed):
        """Whether a change to ``side`` is safe on the perceived state (see the module)."""
        s = self.settings
        front, rear = _SLOT[f"{side}_front"], _SLOT[f"{side}_rear"]
        ego_new = self.accel_cap(v, gap[..., front], speed[..., front])
        follower_new = self.accel_cap(speed[..., rear], gap[..., rear], v)
        alongside = (gap[..., front] == 0.0) | (gap[..., rear] == 0.0)
        # gaps in `lane_change_s` at today's speeds (inf stays inf: an empty slot)
        front_later = gap[..., front] + (speed[..., front] - v) * s.lane_change_s
        rear_later = gap[..., rear] + (v - speed[..., rear]) * s.lane_change_s
        lasting = (front_later >= s.min_gap_m) & (rear_later >= s.min_gap_m)
        braking = (ego_new > -s.safe_decel_mps2) & (follower_new > -s.safe_decel_mps2)
        return ~alongside & lasting & braking

    @torch.no_grad()
    def forward(self, observation: torch.Tensor, action_mask: torch.Tensor):
        return self.filter(observation, self.policy(observation, action_mask))

    @torch.no_grad()
    def filter(self, observation: torch.Tensor, out: tuple):
        """The policy's outputs ``out`` on ``observation``, made safe (further outputs pass
        through)."""
        lane = np.array(out[0], dtype=np.int64)
        params = np.array(out[1], dtype=np.float32)  # (..., K, P)
        v, _, gap, speed = perceived_traffic(observation, self.range_m)
        for choice, side in _SIDE.items() if self.settings.lane_change else ():
            unsafe = (lane == choice) & ~self.lane_change_safe(side, v, gap, speed)
            lane = np.where(unsafe, KEEP, lane)
        if self.settings.longitudinal:
            params = self._capped(lane, params, v, gap, speed)
        return (torch.as_tensor(lane), torch.as_tensor(params), *out[2:])

    def overrode(self, out: tuple, safe: tuple) -> torch.Tensor:
        """Where the shield changed the policy's action (its lane or its parameters)."""
        lane = torch.as_tensor(out[0]) != safe[0]
        params = (torch.as_tensor(out[1]) != safe[1]).flatten(-2).any(-1)
        return lane | params

    def _capped(self, lane, params, v, gap, speed):
        """The executed slot's velocity change capped at the leaders' IDM bound."""
        own = _SLOT["own_front"]
        cap = self.accel_cap(v, gap[..., own], speed[..., own])
        for choice, side in _SIDE.items():
            target = _SLOT[f"{side}_front"]
            target_cap = self.accel_cap(v, gap[..., target], speed[..., target])
            cap = np.where(lane == choice, np.minimum(cap, target_cap), cap)
        command = np.take_along_axis(params[..., 1], lane[..., None], axis=-1)[..., 0]
        safe = np.minimum(command, np.clip(cap / self.accel_scale, -1.0, 1.0))
        np.put_along_axis(params[..., 1], lane[..., None], safe[..., None], axis=-1)
        return params


class UnderShield(nn.Module):
    """A collector's policy under the shield, to train under it: its outputs are the
    executed, shielded action (what a replay buffer then stores), then ``OVERRODE``: where
    the shield changed the policy's action. ``collapsed``: the policy's third output is
    P-DDPG's collapsed action (K scores, then the K x P parameters), rewritten as the
    executed action's."""

    def __init__(self, shielded: Shielded, collapsed: bool = False) -> None:
        super().__init__()
        self.shielded, self.collapsed = shielded, collapsed  # around the collector's policy

    def forward(self, observation, action_mask):
        out = self.shielded.policy(observation, action_mask)
        safe = self.shielded.filter(observation, out)
        if self.collapsed:
            safe = (*safe[:2], _collapsed(out[2], out[0], *safe[:2]), *safe[3:])
        return (*safe, self.shielded.overrode(out, safe))


def _collapsed(collapsed, lane, safe_lane, safe_params):
    """P-DDPG's collapsed action (scores, then the flat parameters) of the executed action:
    unchanged where the shield left the action alone; else scores one-hot at the executed
    lane (+1, -1 elsewhere, as the warm-up's rule actions are stored) and its parameters."""
    collapsed = torch.as_tensor(collapsed).clone()
    changed_lane = torch.as_tensor(lane) != safe_lane
    choices = safe_params.shape[-2]
    one_hot = torch.nn.functional.one_hot(safe_lane, choices).to(collapsed.dtype) * 2.0 - 1.0
    scores = torch.where(changed_lane[..., None], one_hot, collapsed[..., :choices])
    flat = safe_params.flatten(-2).to(collapsed.dtype)
    return torch.cat([scores, flat], dim=-1)
