"""The reward's terms on hand-computed cases, and the lane-change term's wiring in the env."""

from __future__ import annotations

import math

import numpy as np
import pytest

from enead.decision.observation import surroundings
from enead.decision.reward import (
    RewardSettings,
    lane_change,
    new_lane_traffic,
    reward_terms,
    safety,
    total,
)

SETTINGS = RewardSettings()
INF = math.inf


def test_safety_is_the_clipped_log_of_ttc_over_the_threshold():
    assert safety(2.0, 4.0) == pytest.approx(math.log(0.5))
    assert safety(0.01, 4.0) == -1.0 and safety(5.0, 4.0) == 0.0 and safety(-1.0, 4.0) == 0.0


@pytest.mark.parametrize(
    ("front", "rear", "expected"),
    [
        ((INF, 0.0), (INF, 0.0), 0.0),  # an empty lane
        ((30.0, 0.0), (30.0, 0.0), 0.0),  # vehicles at the ego's speed: no TTC
        ((2.0, 5.0), (INF, 0.0), -1.0),  # closer than the minGap ahead, even if leaving
        ((0.0, 0.0), (INF, 0.0), -1.0),  # alongside
        ((20.0, -10.0), (INF, 0.0), math.log(2.0 / 4.0)),  # closing on the new leader: TTC 2 s
        ((INF, 0.0), (30.0, 10.0), math.log(3.0 / 4.0)),  # a faster follower: TTC 3 s
        ((20.0, -10.0), (30.0, 10.0), math.log(2.0 / 4.0)),  # the worse of the two
        ((20.0, 10.0), (30.0, -10.0), 0.0),  # both moving away
    ],
)
def test_the_lane_change_term_is_the_new_lanes_worse_safety(front, rear, expected):
    assert lane_change(*front, *rear, SETTINGS) == pytest.approx(expected)


def test_the_new_lanes_traffic_comes_from_the_true_slots():
    # boxes in the ego frame (x forward, y left), 4.5 m long, lanes 3.2 m wide
    xy = np.array([[12.5, 3.2], [-14.5, 3.2], [1.0, -3.2]])
    length = np.full(3, 4.5)
    velocity = np.array([15.0, 25.0, 20.0])
    truth = surroundings(xy, length, velocity, 20.0, 4.5, 0.0, 3.2)
    front_gap, front_rel, rear_gap, rear_rel = new_lane_traffic(truth, left=True)
    assert (front_gap, front_rel) == pytest.approx((8.0, -5.0))  # 12.5 - 2.25 - 2.25
    assert (rear_gap, rear_rel) == pytest.approx((10.0, 5.0))
    assert new_lane_traffic(truth, left=False)[0] == 0.0  # overlapping the ego: alongside
    assert new_lane_traffic(truth, left=False)[2] == INF  # nobody behind on the right


def test_the_term_counts_only_on_a_lane_change_and_only_with_its_weight():
    common = {
        "ttc_s": INF,
        "speed_mps": 20.0,
        "limit_mps": 25.0,
        "jerk_mps3": 0.0,
        "rear_decel_mps2": 0.0,
        "impact_window": False,
        "lane_centre_offset_m": 0.0,
        "lane_width_m": 3.2,
        "collided": False,
    }
    keep = reward_terms(SETTINGS, **common)
    change = reward_terms(SETTINGS, **common, new_lane=(0.0, 0.0, INF, 0.0))
    assert keep["lane_change"] == 0.0 and change["lane_change"] == -1.0
    assert total(SETTINGS, change) == total(SETTINGS, keep)  # weight 0: the paper's reward
    weighted = RewardSettings(weights={**SETTINGS.weights, "lane_change": 2.0})
    assert total(weighted, change) == pytest.approx(total(weighted, keep) - 2.0)


@pytest.mark.sumo
def test_the_env_scores_the_term_on_lane_change_decisions_only(tmp_path):
    from enead.decision.env import KEEP, LEFT, RIGHT, DrivingEnv

    env = DrivingEnv(
        {
            "routes": {"count": 10, "duration_s": 8.0, "bands": ["high"]},  # dense: gaps close
            "perception": {"mode": "ground_truth"},
        },
        cache_dir=tmp_path,
    )
    try:
        observation, _ = env.reset(seed=0, options={"route": 0})
        decided, scored = [], []
        for step in range(80):
            lane = (LEFT, KEEP, RIGHT, KEEP)[step % 4]
            allowed = bool(observation["action_mask"][lane])
            params = np.zeros((3, 2), np.float32)
            observation, _, terminated, truncated, info = env.step({"lane": lane, "params": params})
            decided.append(lane != KEEP and allowed and not info["masked_action"])
            scored.append(info["rewards"]["lane_change"] != 0.0)
            assert -1.0 <= info["rewards"]["lane_change"] <= 0.0
            if terminated or truncated:
                break
        assert any(decided)  # the route let the ego change lanes
        assert any(scored)  # and at least one change went into a closing or occupied gap
        assert not any(s and not d for s, d in zip(scored, decided, strict=True))
    finally:
        env.close()
