"""The highway-env backend: same spaces, rewards and metrics as the SUMO backend."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import enead.decision  # noqa: F401  (registers the ids)
from enead.decision.env import KEEP, LEFT, DrivingEnv

ROUTES = {"count": 10, "duration_s": 4.0, "bands": ["low"]}


def action(lane: int = KEEP, accel: float = 0.0, steer: float = 0.0) -> dict:
    params = np.zeros((3, 2), dtype=np.float32)
    params[lane] = (steer, accel)
    return {"lane": lane, "params": params}


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    env = DrivingEnv(
        {"backend": "highway", "routes": ROUTES, "perception": {"mode": "ground_truth"}},
        cache_dir=tmp_path_factory.mktemp("cache"),
    )
    yield env
    env.close()


def test_gymnasium_check_env_passes_on_highway(env):
    check_env(env, skip_render_check=True)


def test_registered_highway_id_and_the_same_spaces(tmp_path, env):
    made = gym.make("enead/DrivingHighway-v0", cache_dir=tmp_path)
    try:
        sumo = DrivingEnv({"routes": ROUTES}, cache_dir=tmp_path)
        assert made.observation_space == sumo.observation_space == env.observation_space
        assert made.action_space == sumo.action_space == env.action_space
        sumo.close()
    finally:
        made.close()


def test_the_steering_offset_persists_and_lane_changes_work(env):
    env.reset(seed=0, options={"route": 0})
    width = env.lane_width_m
    start = env.backend.ego().lane
    for _ in range(30):  # 3 s with a steering offset: highway-env re-runs the controller
        env.step(action(steer=1.0))
    assert env.backend.ego().lateral_offset_m == pytest.approx(
        env.settings.steer_offset_m, abs=0.15
    )
    for _ in range(20):  # back to the lane centre: a lane change needs a settled ego
        env.step(action())
    _, _, _, _, info = env.step(action(LEFT))
    assert not info["masked_action"]
    for _ in range(40):
        observation, *_ = env.step(action())
    assert env.backend.ego().lane == start + 1
    assert abs(env.backend.ego().lateral_offset_m) < 0.3 * width


def test_an_episode_reports_metrics_with_the_energy_model(env):
    env.reset(seed=1, options={"route": 0})
    while True:
        _, _, terminated, truncated, info = env.step(action(accel=0.2))
        if terminated or truncated:
            break
    episode = info["episode"]
    assert truncated and episode["steps"] == 40 and episode["collisions"] == 0
    assert episode["ene_d"] > 0.0 and episode["vel"] > 0.0
    assert set(info["rewards"]) == {
        "safety",
        "efficiency",
        "comfort",
        "impact",
        "lane_centre",
        "lane_change",
        "collision",
    }
