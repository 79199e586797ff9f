"""The agents on another env: ParamTarget, the decision_gym experiment, adaptive exploration."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from enead.config import ConfigError, validate_node
from enead.decision import PARAM_TARGET_ID
from enead.decision.agents.policy import ExplorationSettings, PDQNPolicy
from enead.decision.gym_experiment import Settings, greedy_episodes, mean_interval
from enead.decision.module import DecisionModule, load_policy

from .conftest import run_cli


def test_param_target_pays_what_its_docstring_says():
    env = gym.make(PARAM_TARGET_ID, steps=2, wrong_ends=True)
    state, _ = env.reset(seed=3)
    right = int(state[1] > 0)
    target = state[0] if right == 0 else -state[0]
    params = np.zeros((2, 1), np.float32)
    params[right, 0] = target
    state, reward, terminated, _, _ = env.step({"lane": right, "params": params})
    assert reward == pytest.approx(0.5) and not terminated  # 1 / steps, one step to go
    wrong = 1 - int(state[1] > 0)
    _, reward, terminated, _, _ = env.step({"lane": wrong, "params": params})
    assert reward == pytest.approx(-0.25) and terminated
    env = gym.make(PARAM_TARGET_ID, steps=3)  # without wrong_ends: always 3 steps
    env.reset(seed=0)
    ends = [env.step({"lane": 0, "params": params})[2] for _ in range(3)]
    assert ends == [False, False, True]


def test_an_unknown_env_id_is_named_with_what_is_registered():
    with pytest.raises(
        ConfigError, match=r"decision: env_id = 'NoSuchEnv-v9'.*enead/ParamTarget-v0"
    ):
        validate_node({"env_id": "NoSuchEnv-v9"}, Settings, "decision")
    with pytest.raises(ConfigError, match=r"env_kwargs.*laps"):
        validate_node({"env_kwargs": {"laps": 3}}, Settings, "decision")


class ThreeParameters(gym.Env):
    """Three choices of three parameters, a Box observation: the reward is the negative
    distance of the chosen choice's parameters to 0.5 (optimal return 0)."""

    def __init__(self):
        self.observation_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.action_space = spaces.Dict(
            {"lane": spaces.Discrete(3), "params": spaces.Box(-1.0, 1.0, (3, 3), np.float32)}
        )

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.np_random.uniform(-1, 1, 4).astype(np.float32), {}

    def step(self, action):
        chosen = np.asarray(action["params"])[int(action["lane"])]
        reward = -float(np.abs(chosen - 0.5).sum())
        return self.np_random.uniform(-1, 1, 4).astype(np.float32), reward, True, False, {}


def test_one_std_serves_every_parameter_and_annealing_follows_the_run():
    exploration = ExplorationSettings(noise_start=[0.3], noise_end=[0.1])
    policy = PDQNPolicy(None, None, 3, 3, exploration.for_run(900))
    assert policy.exploration.anneal_frames == 300  # a third of the run's frames
    assert policy.noise_std().tolist() == pytest.approx([0.3, 0.3, 0.3])
    policy.frames.fill_(150)
    assert policy.noise_std().tolist() == pytest.approx([0.2, 0.2, 0.2])
    kept = ExplorationSettings(anneal_frames=50_000).for_run(900)
    assert kept.anneal_frames == 50_000  # an explicit value is kept
    with pytest.raises(ValueError, match=r"exploration\.noise_start.*this env has 3"):
        PDQNPolicy(None, None, 3, 3, ExplorationSettings().for_run(900))  # 2 stds, 3 params


def test_a_foreign_env_trains_with_a_random_warm_up():
    """The warm-up on an env without the rule driver (it failed with "cannot reshape array
    of size 2 into shape (6,3)" before the random warm-up)."""
    from torchrl.collectors import Collector

    from enead.decision.wrappers import to_torchrl

    def make_collector(policy):
        env = to_torchrl(ThreeParameters())
        env.set_seed(0)
        return Collector(env, policy, frames_per_batch=50)

    agent = {"name": "enead", "exploration": {"noise_start": [0.3], "noise_end": [0.05]}}
    module = DecisionModule(
        agent,
        4,
        3,
        3,
        total_frames=200,
        frames_per_batch=50,
        updates_per_frame=0.5,
        warmup_frames=100,
        learn_start=100,
        make_collector=make_collector,
    )
    import pytorch_lightning as pl

    pl.Trainer(max_epochs=1, logger=False, enable_checkpointing=False).fit(module)
    assert module.frames == 200 and module.updates > 0


def test_decision_gym_at_ci_size_reports_the_saved_policy(tmp_path):
    done = run_cli(
        "-m",
        "enead.train",
        "+experiment=decision_gym",
        "+smoke=ci",
        "agent=pdqn",
        f"hydra.run.dir={tmp_path}",
        timeout=600,  # a hang guard, not a speed check
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["agent"] == "pdqn" and metrics["training"]["frames"] == 600
    assert [e["frames"] for e in metrics["evaluations"]] == [300]  # the hook, then the end
    assert (tmp_path / "learning.png").is_file()
    # the policy file, loaded on its own, gives the final evaluation's returns exactly
    episodes = greedy_episodes(
        load_policy(tmp_path / "policy.pt"), lambda: gym.make(PARAM_TARGET_ID), 50, 1_000_000, 10
    )
    assert [e["return"] for e in episodes] == [e["return"] for e in metrics["episodes"]]
    test = metrics["test"]
    assert test["return_mean"] == pytest.approx(np.mean([e["return"] for e in episodes]))
    assert test["return_ci95"][0] <= test["return_mean"] <= test["return_ci95"][1]


def test_the_mean_interval_covers_a_known_mean():
    rng = np.random.default_rng(0)
    covered = sum(
        low <= 0.0 <= high
        for low, high in (mean_interval(rng.normal(0.0, 1.0, 200).tolist(), s) for s in range(40))
    )
    assert covered >= 34  # 95 % nominal over 40 samples: at least 34 covers (binomial 1 %)
    assert mean_interval([0.5, 0.5]) == [0.5, 0.5]
