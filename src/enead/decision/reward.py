"""The hybrid driving reward, each term named (info["rewards"]), from the ground truth.

Terms (each in [-1, 1] before its weight; the paper's design after AUTO, Xia et al. 2024):

- ``safety``: clip(log(TTC / G), -1, 0) for 0 <= TTC <= G (G = 4 s), else 0;
- ``efficiency``: v / v_limit up to the limit, exp(v_limit - v) above it (speeding costs);
- ``comfort``: -clip((jerk / jerk_ref)^2, 0, 1), jerk = acceleration change per second;
- ``impact``: -clip(deceleration of the rear vehicle / 3 m/s^2, 0, 1) while an impact window
  is open (after the ego changed lanes or braked hard);
- ``lane_centre``: -clip(|offset from the target lane's centre| / half a lane, 0, 1);
- ``collision``: -1 on the step of a collision, which ends the episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from enead.config.schemas import spec

TERMS = ("safety", "efficiency", "comfort", "impact", "lane_centre", "collision")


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
            "collision": 10.0,
        },
        help="weight of each term in the total",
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
) -> dict[str, float]:
    """Every term's value (before weights) for one decision step."""
    impact = 0.0
    if impact_window:
        impact = -min(1.0, max(0.0, rear_decel_mps2) / settings.impact_decel_ref_mps2)
    return {
        "safety": safety(ttc_s, settings.ttc_threshold_s),
        "efficiency": efficiency(speed_mps, limit_mps),
        "comfort": -min(1.0, (jerk_mps3 / settings.jerk_ref_mps3) ** 2),
        "impact": impact,
        "lane_centre": -min(1.0, abs(lane_centre_offset_m) / (lane_width_m / 2.0)),
        "collision": -1.0 if collided else 0.0,
    }


def total(settings: RewardSettings, terms: dict[str, float]) -> float:
    return float(sum(settings.weights.get(name, 0.0) * value for name, value in terms.items()))
