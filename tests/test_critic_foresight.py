"""The critic-foresight script's measurements (tests/benchmarks/critic_foresight.py) on
networks whose answer is known by construction: a dead actor, a critic that prefers
braking, a discounted return computed by hand."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
import torch

from enead.decision.agents.networks import ParamActor, ParamCritic
from enead.decision.agents.policy import GreedyPolicy

_FOLDER = Path(__file__).parent / "benchmarks"


@pytest.fixture(scope="module")
def foresight():
    sys.path.insert(0, str(_FOLDER))  # the script imports collision_causes from its folder
    try:
        spec = importlib.util.spec_from_file_location(
            "critic_foresight", _FOLDER / "critic_foresight.py"
        )
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.path.remove(str(_FOLDER))


def test_the_discounted_return_is_summed_backwards(foresight):
    assert foresight._returns([1.0, 1.0, -10.0], 0.5).tolist() == [-1.0, -4.0, -10.0]


def test_an_actor_whose_second_layer_died_has_no_live_units_and_no_spread(foresight):
    torch.manual_seed(0)
    actor = ParamActor(5, 3, 2, hidden=16)
    states = torch.randn(200, 5)
    healthy = foresight.actor_units(actor, states)
    assert healthy["live_units"][0][1] == healthy["live_units"][1][1] == 16
    assert healthy["live_units"][1][0] > 0 and min(healthy["output_std"]) > 0
    with torch.no_grad():
        actor.body[2].bias.fill_(-1e3)  # every second-layer pre-activation below 0
    dead = foresight.actor_units(actor, states)
    assert dead["live_units"][1][0] == 0
    assert max(dead["output_std"]) == 0.0


class _BrakingCritic(torch.nn.Module):
    """Q(s, k, x) = -(a_keep + 1)^2 for every k: full braking of the keep choice is best."""

    def forward(self, observation, params):
        accel = params.unflatten(-1, (3, 2))[..., 1, 1]
        return (-((accel + 1.0) ** 2)).unsqueeze(-1).expand(*accel.shape, 3)


class _Greedy(torch.nn.Module):
    def __init__(self, actor, critic):
        super().__init__()
        self.actor, self.critic = actor, critic

    def forward(self, observation, action_mask):
        x = self.actor(observation)
        return torch.tensor(1), x.unflatten(-1, (3, 2))


def test_the_reader_finds_the_critics_best_braking_and_its_slopes(foresight):
    torch.manual_seed(0)
    actor = ParamActor(5, 3, 2, hidden=16)
    reader = foresight.CriticReader(GreedyPolicy(_Greedy(actor, _BrakingCritic())))
    observation = torch.randn(5)
    reader(observation, torch.ones(3, dtype=torch.bool))
    with torch.no_grad():
        x = actor(observation)
    assert reader.q_chosen == [pytest.approx(float(-((x[3] + 1) ** 2)))]
    assert reader.q_braking == [0.0]  # full braking is the critic's optimum
    assert reader.q_braking[0] > reader.q_chosen[0]
    actor_accel, best, own, summed = reader.accel[0]
    assert actor_accel == pytest.approx(float(x[3]))
    assert best == -1.0
    assert own == pytest.approx(-2.0 * (actor_accel + 1.0), rel=1e-5)  # dQ/da < 0: brake
    assert summed == pytest.approx(3.0 * own, rel=1e-5)  # three heads, the same slope
    assert reader.changing == [0.0]


def test_a_real_critic_is_read_without_error(foresight):
    torch.manual_seed(1)
    actor, critic = ParamActor(5, 3, 2, hidden=8), ParamCritic(5, 3, 2, hidden=8)
    reader = foresight.CriticReader(GreedyPolicy(_Greedy(actor, critic)))
    reader(torch.randn(5), torch.ones(3, dtype=torch.bool))
    assert len(reader.q_chosen) == len(reader.accel) == len(reader.seen) == 1
    assert reader.accel[0][1] in foresight.ACCEL_GRID.tolist()
