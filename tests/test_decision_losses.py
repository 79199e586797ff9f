"""The P-DQN family's losses against the equations, computed by hand on small networks."""

from __future__ import annotations

import copy

import pytest
import torch
from tensordict import TensorDict
from torchrl.objectives import SoftUpdate

from enead.decision.agents.losses import (
    MASKED_Q,
    PDDPGLoss,
    PDQNLoss,
    inverting_gradients,
)
from enead.decision.agents.networks import (
    CollapsedActor,
    CollapsedCritic,
    ParamActor,
    ParamCritic,
)

OBS, K, P, B = 5, 3, 2, 16


def batch(terminated=None, has_next=None, seed=0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    mask = torch.ones(B, K, dtype=torch.int8)
    mask[::3, 0] = 0  # some rows cannot change left
    return TensorDict(
        {
            "observation": torch.randn(B, OBS, generator=g),
            "action_mask": torch.ones(B, K, dtype=torch.int8),
            "lane": torch.randint(0, K, (B,), generator=g),
            "params": torch.rand(B, K, P, generator=g) * 2 - 1,
            "collapsed_action": torch.rand(B, K + K * P, generator=g) * 2 - 1,
            "next": {
                "observation": torch.randn(B, OBS, generator=g),
                "action_mask": mask,
                "reward": torch.randn(B, 1, generator=g),
                "terminated": terminated
                if terminated is not None
                else torch.zeros(B, 1, dtype=torch.bool),
            },
            "next_executed_params": torch.rand(B, K, P, generator=g) * 2 - 1,
            "has_next_action": has_next
            if has_next is not None
            else torch.ones(B, dtype=torch.bool),
        },
        [B],
    )


def networks(seed=0):
    torch.manual_seed(seed)
    return ParamActor(OBS, K, P, 8), ParamCritic(OBS, K, P, 8)


def by_hand_target(actor, critic, data, gamma, beta_1):
    """y = r + gamma (1 - terminated) (max_k Q'(s', k, x'(s')) - beta_1 ||x'(s') - a_{t+1}||^2)."""
    with torch.no_grad():
        s_next = data["next", "observation"]
        x_next = actor(s_next)
        q_next = critic(s_next, x_next)
        q_next[~data["next", "action_mask"].bool()] = MASKED_Q
        penalty = ((x_next - data["next_executed_params"].flatten(-2)) ** 2).sum(-1)
        penalty = penalty * data["has_next_action"].float()
        alive = 1 - data["next", "terminated"].squeeze(-1).float()
        return data["next", "reward"].squeeze(-1) + gamma * alive * (
            q_next.max(-1).values - beta_1 * penalty
        )


@pytest.mark.parametrize("beta_1", [0.0, 0.4])
def test_critic_loss_is_the_regularised_td_error(beta_1):
    actor, critic = networks()
    reference_actor, reference_critic = copy.deepcopy(actor), copy.deepcopy(critic)
    loss = PDQNLoss(actor, critic, gamma=0.9, target_penalty=beta_1)
    data = batch()
    y = by_hand_target(reference_actor, reference_critic, data, 0.9, beta_1)
    q = reference_critic(data["observation"], data["params"].flatten(-2))
    q_taken = q[torch.arange(B), data["lane"]]
    expected = ((q_taken - y) ** 2).mean()
    value, td_error = loss.loss_critic(data)
    assert value.item() == pytest.approx(expected.item(), rel=1e-5)
    assert torch.allclose(td_error, (q_taken - y).detach(), atol=1e-5)


def test_terminated_stops_bootstrapping_and_truncated_does_not():
    actor, critic = networks()
    loss = PDQNLoss(actor, critic, gamma=0.9, target_penalty=0.4)
    terminated = torch.zeros(B, 1, dtype=torch.bool)
    terminated[:4] = True
    cut = torch.ones(B, dtype=torch.bool)
    cut[4:8] = False  # truncated: no a_{t+1}, but the value still bootstraps
    data = batch(terminated=terminated, has_next=cut)
    _, td_error = loss.loss_critic(data)
    q = critic(data["observation"], data["params"].flatten(-2))[torch.arange(B), data["lane"]]
    y = q.detach() - td_error
    reward = data["next", "reward"].squeeze(-1)
    assert torch.allclose(y[:4], reward[:4], atol=1e-6)  # no bootstrap after a terminal
    with torch.no_grad():
        x_next = actor(data["next", "observation"][4:8])
        q_next = critic(data["next", "observation"][4:8], x_next)
        q_next[~data["next", "action_mask"][4:8].bool()] = MASKED_Q
    assert torch.allclose(y[4:8], reward[4:8] + 0.9 * q_next.max(-1).values, atol=1e-5)


def test_inverting_gradients_shrink_towards_the_bound():
    x = torch.tensor([-1.0, -0.5, 0.0, 0.5, 1.0])
    up = inverting_gradients(torch.ones(5), x)
    down = inverting_gradients(-torch.ones(5), x)
    assert torch.allclose(up, torch.tensor([1.0, 0.75, 0.5, 0.25, 0.0]))
    assert torch.allclose(down, -torch.tensor([0.0, 0.25, 0.5, 0.75, 1.0]))


def test_actor_gradient_is_mpdqns_inverted_gradient_of_the_summed_q():
    """MP-DQN's procedure: dQ/dx, inverted, then x.backward(-inverted) into the actor."""
    actor, critic = networks(1)
    reference_actor, reference_critic = copy.deepcopy(actor), copy.deepcopy(critic)
    loss = PDQNLoss(actor, critic, gamma=0.9)
    data = batch(seed=3)
    loss.loss_actor(data).backward()
    ours = [p.grad.clone() for p in loss.actor_network_params.values(True, True)]

    x = reference_actor(data["observation"])
    x_leaf = x.detach().requires_grad_()
    reference_critic(data["observation"], x_leaf).sum().backward()
    delta = inverting_gradients(x_leaf.grad, x_leaf.detach())
    x.backward(-delta / B)  # the mean over the batch
    theirs = [p.grad for p in reference_actor.parameters()]
    for a, b in zip(ours, theirs, strict=True):
        assert torch.allclose(a, b, atol=1e-6)
    # the critic gets no gradient from the actor's loss
    assert all(p.grad is None for p in loss.value_network_params.values(True, True))


def test_rpdqn_adds_the_actor_regulariser():
    actor, critic = networks(2)
    plain = PDQNLoss(copy.deepcopy(actor), copy.deepcopy(critic), gamma=0.9)
    regularised = PDQNLoss(actor, critic, gamma=0.9, actor_regulariser=0.4)
    data = batch(seed=4)
    with torch.no_grad():
        x = actor(data["observation"])
    term = 0.4 * ((x - data["params"].flatten(-2)) ** 2).sum(-1).mean()
    difference = regularised.loss_actor(data) - plain.loss_actor(data)
    assert difference.item() == pytest.approx(term.item(), rel=1e-5)


def test_pddpg_losses_by_hand():
    torch.manual_seed(5)
    actor, critic = CollapsedActor(OBS, K, P, 8), CollapsedCritic(OBS, K, P, 8)
    reference_actor, reference_critic = copy.deepcopy(actor), copy.deepcopy(critic)
    loss = PDDPGLoss(actor, critic, gamma=0.9)
    data = batch(seed=6)
    with torch.no_grad():
        s_next = data["next", "observation"]
        bootstrap = reference_critic(s_next, reference_actor(s_next)).squeeze(-1)
        y = data["next", "reward"].squeeze(-1) + 0.9 * bootstrap
    q = reference_critic(data["observation"], data["collapsed_action"]).squeeze(-1)
    value, _ = loss.loss_critic(data)
    assert value.item() == pytest.approx(((q - y) ** 2).mean().item(), rel=1e-5)
    assert loss.loss_actor(data).requires_grad


def test_soft_update_moves_targets_by_tau():
    actor, critic = networks()
    loss = PDQNLoss(actor, critic, gamma=0.9)
    updater = SoftUpdate(loss, tau=0.01)
    updater.step()  # torchrl's first step copies the online parameters (targets start equal)
    before = loss.target_actor_network_params.clone()
    with torch.no_grad():
        for p in loss.actor_network_params.values(True, True):
            p.add_(1.0)
    updater.step()
    for key, target in loss.target_actor_network_params.items(True, True):
        online = loss.actor_network_params[key]
        assert torch.allclose(target, 0.99 * before[key] + 0.01 * online, atol=1e-6)


class _SwapPerCall:
    """The losses as they were before their networks were bound once (bf5d698): each call
    swaps its parameter set into the module with tensordict's ``to_module`` context."""

    def _params(self, network: str, which: str):
        params = getattr(self, f"{'target_' if which == 'target' else ''}{network}_params")
        return params.detach() if which == "detached" else params

    def _actor(self, which, observation):
        with self._params("actor_network", which).to_module(self.actor_network):
            return self.actor_network(observation)

    def _critic(self, which, observation, x):
        with self._params("value_network", which).to_module(self.value_network):
            return self.value_network(observation, x)


class _SwappingPDQN(_SwapPerCall, PDQNLoss):
    pass


class _SwappingPDDPG(_SwapPerCall, PDDPGLoss):
    pass


def _train(loss, updates: int) -> list[float]:
    """``updates`` critic and actor steps with soft target updates, as the module does."""
    actor_optim = torch.optim.Adam(loss.actor_network_params.values(True, True), lr=1e-2)
    critic_optim = torch.optim.Adam(loss.value_network_params.values(True, True), lr=1e-2)
    losses = []
    for step in range(updates):
        data = batch(seed=step)
        value, _ = loss.loss_critic(data)
        critic_optim.zero_grad()
        value.backward()
        critic_optim.step()
        actor_loss = loss.loss_actor(data)
        actor_optim.zero_grad()
        actor_loss.backward()
        actor_optim.step()
        loss.soft_update(0.05)
        losses += [value.item(), actor_loss.item()]
    return losses


@pytest.mark.parametrize("name", ["pdqn", "pddpg"])
def test_bound_networks_train_bit_for_bit_as_swapping_them_in_per_call(name):
    """The networks bound once see every optimiser and soft-update step in place: 30 updates
    give the swap-per-call form's losses and parameters exactly (and a state reloaded into
    new tensors is picked up)."""
    make = {
        "pdqn": lambda loss_class: loss_class(*networks(), gamma=0.9, target_penalty=0.4),
        "pddpg": lambda loss_class: loss_class(
            CollapsedActor(OBS, K, P, 8), CollapsedCritic(OBS, K, P, 8), gamma=0.9
        ),
    }[name]
    swapping = {"pdqn": _SwappingPDQN, "pddpg": _SwappingPDDPG}[name]
    bound = {"pdqn": PDQNLoss, "pddpg": PDDPGLoss}[name]
    torch.manual_seed(3)
    reference = make(swapping)
    torch.manual_seed(3)
    ours = make(bound)
    assert _train(ours, 30) == _train(reference, 30)
    for key, value in reference.state_dict().items():
        assert torch.equal(ours.state_dict()[key], value), key
    moved = copy.deepcopy(ours)  # new tensors: the copy binds them, not the original's
    assert _train(moved, 5) == _train(copy.deepcopy(reference), 5)
