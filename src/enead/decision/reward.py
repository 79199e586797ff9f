"""The hybrid driving reward, each term named (info["rewards"]), from the ground truth.

Terms (each in [-1, 1] before its weight; the paper's design after AUTO, Xia et al. 2024):

- ``safety``: clip(log(TTC / G), -1, 0) for 0 <= TTC <= G (G = 4 s), else 0;
- ``efficiency``: v / v_limit up to the limit, exp(v_limit - v) above it (speeding costs);
- ``comfort``: -clip((jerk / jerk_ref)^2, 0, 1), jerk = acceleration change per second;
- ``impact``: -clip(deceleration of the rear vehicle / 3 m/s^2, 0, 1) while an impact window
  is open (after the ego changed lanes or braked hard);
- ``lane_centre``: -clip(|offset from the target lane's centre| / half a lane, 0, 1);
- ``lane_change`` (beyond the paper, weight 0 by default): on a step that decides a lane
  change, the safety term of the target lane's front and rear vehicles (the worse of the
  two, from their TTC with the ego), -1 when one of them is closer than
  ``lane_change_min_gap_m`` (alongside included); 0 on every other step. The TTC-only
  ``safety`` term sees the own lane's leader alone, so a change into an occupied gap costs
  nothing until the collision (docs/decision.md, the cause analysis);
- ``collision``: -1 on the step of a collision, which ends the episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from enead.config.schemas import spec
from enead.decision.observation import SLOTS, Surroundings

TERMS = ("safety", "efficiency", "comfort", "impact", "lane_centre", "lane_change", "collision")


@dataclass
class RewardSettings:
    ttc_threshold_s: float = spec(
        4.0, help="G: TTC below this is unsafe (TTC-R's threshold too)", unit="s", exclusive_min=0
    )
    jerk_ref_mps3: float = spec(
        6.0, help="jerk at which comfort reaches -1", unit="m/s^3", exclusive_min=0.0
    )
    impact_decel_ref_mps2: float = spec(
        3.0, help="rear deceleration at which impact reaches -1", unit="m/s^2", exclusive_min=0
    )
    weights: dict[str, float] = spec(
        {
            "safety": 1.0,
            "efficiency": 1.0,
            "comfort": 0.5,
            "impact": 1.0,
            "lane_centre": 0.3,
            "lane_change": 0.0,  # not in the paper's reward: a named variant when > 0
            "collision": 10.0,
        },
        help="weight of each term in the total",
        min=0.0,
    )
    lane_change_min_gap_m: float = spec(
        2.5,
        help="lane_change term: a target-lane vehicle closer than this, ahead or behind "
        "(bumper to bumper; SUMO's minGap), counts -1",
        unit="m",
        min=0.0,
    )

    def __post_init__(self) -> None:
        unknown = sorted(set(self.weights) - set(TERMS))
        if unknown:
            raise ValueError(f"reward.weights: unknown term {unknown[0]!r}; allowed: {list(TERMS)}")


def safety(ttc_s: float, threshold_s: float) -> float:
    if 0.0 <= ttc_s <= threshold_s:
        return max(-1.0, min(0.0, math.log(max(ttc_s, 1e-9) / threshold_s)))
    return 0.0


def efficiency(speed_mps: float, limit_mps: float) -> float:
    if speed_mps <= limit_mps:
        return speed_mps / limit_mps
    return math.exp(limit_mps - speed_mps)


def lane_change(
    front_gap_m: float,
    front_relative_mps: float,
    rear_gap_m: float,
    rear_relative_mps: float,
    settings: RewardSettings,
) -> float:
    """The target lane's safety at a lane-change decision: gaps bumper to bumper (>= 0, inf
    when the slot is empty), relative speeds other minus ego."""
    if min(front_gap_m, rear_gap_m) < settings.lane_change_min_gap_m:
        return -1.0
    closing_front = -front_relative_mps  # the ego closing in on the new leader
    ttc_front = front_gap_m / closing_front if closing_front > 0 else math.inf
    ttc_rear = rear_gap_m / rear_relative_mps if rear_relative_mps > 0 else math.inf
    threshold = settings.ttc_threshold_s
    return min(safety(ttc_front, threshold), safety(ttc_rear, threshold))


def new_lane_traffic(truth: Surroundings, left: bool) -> tuple[float, float, float, float]:
    """The new lane's (front gap, front relative speed, rear gap, rear relative speed) from
    the true slots, for ``lane_change``: gaps >= 0 (0 alongside, inf when empty)."""
    side = "left" if left else "right"
    front, rear = SLOTS.index(f"{side}_front"), SLOTS.index(f"{side}_rear")
    gap, relative = truth.gap_m, truth.relative_speed_mps
    return (
        max(0.0, float(gap[front])),
        float(relative[front]),
        max(0.0, -float(gap[rear])),
        float(relative[rear]),
    )


def reward_terms(
    settings: RewardSettings,
    *,
    ttc_s: float,
    speed_mps: float,
    limit_mps: float,
    jerk_mps3: float,
    rear_decel_mps2: float,
    impact_window: bool,
    lane_centre_offset_m: float,
    lane_width_m: float,
    collided: bool,
    new_lane: tuple[float, float, float, float] | None = None,
) -> dict[str, float]:
    """Every term's value (before weights) for one decision step; ``new_lane``: on a step
    that decides a lane change, the new lane's (front gap, front relative speed, rear gap,
    rear relative speed)."""
    impact = 0.0
    if impact_window:
        impact = -min(1.0, max(0.0, rear_decel_mps2) / settings.impact_decel_ref_mps2)
    return {
        "safety": safety(ttc_s, settings.ttc_threshold_s),
        "efficiency": efficiency(speed_mps, limit_mps),
        "comfort": -min(1.0, (jerk_mps3 / settings.jerk_ref_mps3) ** 2),
        "impact": impact,
        "lane_centre": -min(1.0, abs(lane_centre_offset_m) / (lane_width_m / 2.0)),
        "lane_change": 0.0 if new_lane is None else lane_change(*new_lane, settings),
        "collision": -1.0 if collided else 0.0,
    }


def total(settings: RewardSettings, terms: dict[str, float]) -> float:
    return float(sum(settings.weights.get(name, 0.0) * value for name, value in terms.items()))
