"""The safety shield (enead.decision.agents.shield): IDM's interaction bound on the
commanded acceleration and MOBIL's safety criterion on lane changes, on the perceived
observation; and in SUMO, a full-throttle policy that crashes on every route, shielded."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torch import nn

from enead.decision.agents.shield import Shielded, ShieldSettings
from tests.test_decision_agents import rule_observation

RANGE_M, SCALE = 50.0, 3.0
ALLOWED = torch.ones(3, dtype=torch.int8)


class Fixed(nn.Module):
    """A policy that always answers ``lane`` with velocity change ``command`` in every slot."""

    def __init__(self, lane: int, command: float) -> None:
        super().__init__()
        self.lane, self.command = lane, command

    def forward(self, observation, action_mask):
        params = torch.zeros(observation.shape[:-1] + (3, 2))
        params[..., 0] = 0.25  # steering passes through untouched
        params[..., 1] = self.command
        lane = torch.full(observation.shape[:-1], self.lane, dtype=torch.int64)
        return lane, params, "extra"


def shielded(lane: int, command: float, settings: ShieldSettings | None = None) -> Shielded:
    return Shielded(Fixed(lane, command), settings or ShieldSettings(), RANGE_M, SCALE)


def idm_interaction_cap(v, gap, leader_speed, s: ShieldSettings) -> float:
    """Treiber's IDM desired gap, written out: s* = s0 + v T + v dv / (2 sqrt(a b))."""
    desired = s.min_gap_m + max(
        0.0,
        v * s.time_headway_s
        + v * (v - leader_speed) / (2 * math.sqrt(s.max_accel_mps2 * s.comfort_decel_mps2)),
    )
    return SCALE * (1 - (desired / gap) ** 2)


def test_a_free_road_passes_every_action_unchanged():
    observation = rule_observation(25.0, 30.0)
    for lane in (0, 1, 2):
        out = shielded(lane, 1.0)(observation, ALLOWED)
        assert int(out[0]) == lane and out[2] == "extra"
        assert torch.equal(out[1][..., 1], torch.ones(3)) and torch.all(out[1][..., 0] == 0.25)


@pytest.mark.parametrize(("gap", "relative"), [(30.0, -5.0), (12.0, 0.0), (8.0, -8.0), (40.0, 3.0)])
def test_the_acceleration_cap_is_idms_interaction_term(gap, relative):
    settings = ShieldSettings()
    observation = rule_observation(25.0, 30.0, own_front=(gap, relative))
    _, params, _ = shielded(1, 1.0)(observation, ALLOWED)
    expected = np.clip(idm_interaction_cap(25.0, gap, 25.0 + relative, settings) / SCALE, -1, 1)
    assert float(params[1, 1]) == pytest.approx(min(1.0, expected), abs=1e-6)
    assert torch.all(params[[0, 2], 1] == 1.0)  # only the executed slot is capped
    # a braking command below the cap stays as it is
    _, params, _ = shielded(1, -1.0)(observation, ALLOWED)
    assert float(params[1, 1]) == -1.0


def test_a_lane_change_into_an_unsafe_gap_is_kept():
    free = rule_observation(25.0, 30.0)
    assert int(shielded(2, 0.0)(free, ALLOWED)[0]) == 2
    cases = {
        "alongside": {"right_front": (-1.0, 0.0)},
        "a fast follower close behind": {"right_rear": (-6.0, 8.0)},
        "a slow leader close ahead": {"right_front": (6.0, -10.0)},
        "a gap closing within the change": {"right_rear": (-12.0, 7.0)},
    }
    for why, slots in cases.items():
        lane, params, _ = shielded(2, 0.0)(rule_observation(25.0, 30.0, **slots), ALLOWED)
        assert int(lane) == 1, why
    # the other side is unaffected by the right lane's traffic
    blocked_right = rule_observation(25.0, 30.0, right_front=(-1.0, 0.0))
    assert int(shielded(0, 0.0)(blocked_right, ALLOWED)[0]) == 0


def test_each_check_can_be_switched_off_alone():
    """longitudinal=False: an unsafe change is still kept, the command passes unchanged;
    lane_change=False: the change goes through, the command is still capped."""
    unsafe = rule_observation(25.0, 30.0, own_front=(8.0, -8.0), right_front=(-1.0, 0.0))
    lane, params, _ = shielded(2, 1.0, ShieldSettings(longitudinal=False))(unsafe, ALLOWED)
    assert int(lane) == 1 and torch.all(params[..., 1] == 1.0)
    lane, params, _ = shielded(1, 1.0, ShieldSettings(lane_change=False))(unsafe, ALLOWED)
    assert float(params[1, 1]) < 0.0  # braking behind the close, slower leader
    lane, _, _ = shielded(2, 1.0, ShieldSettings(lane_change=False))(unsafe, ALLOWED)
    assert int(lane) == 2


def test_a_lane_change_is_bounded_by_both_leaders():
    observation = rule_observation(25.0, 30.0, own_front=(30.0, -3.0), left_front=(45.0, 0.0))
    _, params, _ = shielded(0, 1.0)(observation, ALLOWED)
    own = idm_interaction_cap(25.0, 30.0, 22.0, ShieldSettings()) / SCALE
    assert float(params[0, 1]) == pytest.approx(np.clip(own, -1, 1), abs=1e-6)


def test_a_batch_gives_each_row_its_own_answer():
    rows = [
        rule_observation(25.0, 30.0),
        rule_observation(25.0, 30.0, own_front=(8.0, -8.0)),
        rule_observation(20.0, 30.0, right_front=(-1.0, 0.0)),
    ]
    shield = shielded(2, 1.0)
    lane, params, _ = shield(torch.stack(rows), torch.ones(3, 3, dtype=torch.int8))
    for i, row in enumerate(rows):
        one_lane, one_params, _ = shield(row, ALLOWED)
        assert int(lane[i]) == int(one_lane) and torch.equal(params[i], one_params)


class FullThrottle(nn.Module):
    def forward(self, observation, action_mask):
        params = torch.zeros(3, 2)
        params[:, 1] = 1.0
        return torch.tensor(1), params


def test_in_sumo_the_shield_keeps_a_full_throttle_policy_from_crashing(tmp_path):
    """On ground truth, accelerating at the bound into traffic crashes on each of the first
    three test routes; under the shield it crashes on none (SUMO decides the contact)."""
    from enead.decision.env import DrivingEnv

    env = DrivingEnv({"perception": {"mode": "ground_truth"}}, split="test")
    shield = Shielded(FullThrottle(), ShieldSettings(), env.world.sensor.range_m, SCALE)
    collided = {"unshielded": [], "shielded": []}
    for name, policy in (("unshielded", FullThrottle()), ("shielded", shield)):
        for route in range(3):
            observation, _ = env.reset(seed=route, options={"route": route})
            done = False
            while not done:
                lane, params = policy(
                    torch.as_tensor(observation["observation"]),
                    torch.as_tensor(observation["action_mask"]),
                )[:2]
                action = {"lane": int(lane), "params": params.numpy()}
                observation, _, terminated, truncated, info = env.step(action)
                done = terminated or truncated
            collided[name].append(info["episode"]["collided"])
    env.close()
    assert collided == {"unshielded": [True] * 3, "shielded": [False] * 3}


class ChangesRight(nn.Module):
    """A warm-up driver that always changes to the right at full throttle."""

    def forward(self, observation, action_mask):
        params = torch.zeros(observation.shape[:-1] + (3, 2))
        params[..., 1] = 1.0
        return torch.full(observation.shape[:-1], 2, dtype=torch.int64), params


def under_shield_module(agent: str, checks=("lane_change",)):
    from enead.decision.module import DecisionModule
    from enead.decision.observation import OBSERVATION_SIZE

    settings = ShieldSettings.with_checks(checks)
    sizes = dict(total_frames=10, frames_per_batch=2, updates_per_frame=0.0, learn_start=100)
    return DecisionModule(
        {"name": agent},
        OBSERVATION_SIZE,
        3,
        2,
        warmup_frames=10,  # the warm-up driver acts: ChangesRight
        rule_driver=ChangesRight(),
        shield=lambda acting: Shielded(acting, settings, RANGE_M, SCALE),
        **sizes,
    )


def collected(module) -> TensorDict:
    """Two collected steps: the right lane blocked alongside, then free; the episode ends."""
    rows = [rule_observation(25.0, 30.0, right_front=(-1.0, 0.0)), rule_observation(25.0, 30.0)]
    batch = TensorDict(
        {"observation": torch.stack(rows), "action_mask": torch.ones(2, 3, dtype=torch.int8)}, [2]
    )
    batch = module.policy(batch)
    batch["next"] = TensorDict(
        {
            "observation": torch.stack(rows),
            "action_mask": torch.ones(2, 3, dtype=torch.int8),
            "reward": torch.zeros(2, 1),
            "done": torch.tensor([[False], [True]]),
            "terminated": torch.tensor([[False], [True]]),
        },
        [2],
    )
    return batch


@pytest.mark.parametrize("agent", ["enead", "pddpg"])
def test_training_under_the_shield_stores_the_executed_action(agent):
    """The collector acts under the shield: into the blocked lane it keeps (1), into the
    free one it changes (2); the transitions stored are those executed actions, and the
    steps it overrode are marked and counted. P-DDPG's collapsed action is the executed one
    (scores one-hot at the executed lane, then its parameters)."""
    from enead.decision.agents.shield import OVERRODE

    module = under_shield_module(agent)
    batch = collected(module)
    assert batch["lane"].tolist() == [1, 2]
    assert batch[OVERRODE].tolist() == [True, False]
    stored = module.transitions(batch)
    assert stored["lane"].tolist() == [1, 2]
    if agent == "pddpg":
        scores = stored["collapsed_action"][:, :3]
        assert scores.tolist() == [[-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]]
        assert torch.equal(stored["collapsed_action"][:, 3:], stored["params"].flatten(-2))
    module._log_episodes = lambda batch: None  # Lightning's log() needs a trainer
    module.log = lambda *args, **kwargs: None
    module._train_on(batch)
    assert module.shield_overrides == 1 and len(module.buffer) == 2


def test_training_under_the_longitudinal_cap_stores_the_capped_command():
    module = under_shield_module("enead", checks=("longitudinal",))
    close = rule_observation(25.0, 30.0, own_front=(8.0, -8.0))
    batch = module.policy(
        TensorDict({"observation": close[None], "action_mask": torch.ones(1, 3)}, [1])
    )
    assert int(batch["lane"][0]) == 2  # no lane check: the change goes through
    assert float(batch["params"][0, 2, 1]) < 1.0  # the executed slot's command capped
    assert torch.all(batch["params"][0, :2, 1] == 1.0)


def test_training_under_an_unknown_check_is_refused_with_the_allowed_ones():
    from enead.config import ConfigError, validate_node
    from enead.decision.gym_experiment import Settings as GymSettings
    from enead.decision.training import TrainingSettings

    with pytest.raises(ConfigError, match=r"decision.training.shield.*'brakes'.*lane_change"):
        validate_node({"shield": ["brakes"]}, TrainingSettings, "decision.training")
    # on another env the shield has no driving observation to read
    with pytest.raises(ConfigError, match=r"decision.training.shield.*unshielded"):
        validate_node({"training": {"shield": ["lane_change"]}}, GymSettings, "decision")


def test_the_documented_shield_overrides_compose(compose_cfg):
    """docs/decision.md's overrides: one check of the evaluation's shield off, training
    under the lane-change check (before 2026-12-25 decision.shield was not in the config,
    so `decision.shield.longitudinal=false` was refused)."""
    from enead.config import validate_node
    from enead.decision.training import TrainingSettings

    cfg = compose_cfg(
        "+experiment=decision",
        "decision.shield.longitudinal=false",
        "decision.training.shield=[lane_change]",
    )
    shield = validate_node(cfg.decision.shield, ShieldSettings, "decision.shield")
    assert shield.longitudinal is False and shield.lane_change is True
    training = validate_node(cfg.decision.training, TrainingSettings, "decision.training")
    assert training.shield == ["lane_change"]
