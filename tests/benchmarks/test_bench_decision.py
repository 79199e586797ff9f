"""Decision environment throughput and the learner's update cost.

Targets (issue: robust decision): at least 1,000 environment steps/s per worker at medium
density under a random policy with perception emulation on `sumo`; the default training
budget within 20 minutes on 2 cores (timed by the experiment itself: training.seconds).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from .throughput_env import drive_randomly, throughput_env

pytestmark = [pytest.mark.benchmark, pytest.mark.sumo]

STEPS = 200


@pytest.fixture(
    scope="module", params=[("emulated", 1.0), ("emulated", 0.0), ("ground_truth", 0.0)]
)
def env(request, tmp_path_factory):
    env = throughput_env(*request.param, tmp_path_factory.mktemp("cache"))
    yield env
    env.close()


def test_env_steps_at_medium_density_random_policy(benchmark, env):
    """STEPS decision steps (two 20 Hz frames each) of a random policy; an episode that ends
    (a collision) resets to route 0 inside the round, its SUMO warm-up included."""
    rng = np.random.default_rng(0)

    def run():
        drive_randomly(env, STEPS, rng)

    benchmark.pedantic(run, rounds=3, iterations=1)
    benchmark.extra_info["steps_per_round"] = STEPS


def test_one_learner_update(benchmark):
    """A critic step, half an actor step and a soft update on a batch of 128."""
    from tensordict import TensorDict

    from enead.decision.agents.losses import PDQNLoss
    from enead.decision.agents.networks import ParamActor, ParamCritic

    torch.set_num_threads(1)
    size, k, p, n = 25, 3, 2, 128
    loss = PDQNLoss(ParamActor(size, k, p), ParamCritic(size, k, p), gamma=0.9, target_penalty=0.4)
    batch = TensorDict(
        {
            "observation": torch.randn(n, size),
            "lane": torch.randint(0, k, (n,)),
            "params": torch.rand(n, k, p) * 2 - 1,
            "next": {
                "observation": torch.randn(n, size),
                "action_mask": torch.ones(n, k, dtype=torch.int8),
                "reward": torch.randn(n, 1),
                "terminated": torch.zeros(n, 1, dtype=torch.bool),
            },
            "next_executed_params": torch.rand(n, k, p) * 2 - 1,
            "has_next_action": torch.ones(n, dtype=torch.bool),
        },
        [n],
    )
    critic_optim = torch.optim.Adam(loss.value_network_params.values(True, True), foreach=True)
    actor_optim = torch.optim.Adam(loss.actor_network_params.values(True, True), foreach=True)
    step = [0]

    def update():
        value, _ = loss.loss_critic(batch)
        critic_optim.zero_grad()
        value.backward()
        critic_optim.step()
        step[0] += 1
        if step[0] % 2 == 0:
            actor = loss.loss_actor(batch)
            actor_optim.zero_grad()
            actor.backward()
            actor_optim.step()
        loss.soft_update(0.01)

    benchmark(update)
