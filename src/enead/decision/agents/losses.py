"""The P-DQN family as torchrl LossModules, the math in a few visible lines.

Batch keys (torchrl's GymWrapper of a Dict(lane, params) action space): ``observation``,
``action_mask``, ``lane``, ``params``, and under ``next``: ``observation``, ``action_mask``,
``reward``, ``terminated``; the training module adds ``next_executed_params`` (a_{t+1}: the
parameters actually executed at t+1, stored with the transition) and ``has_next_action``
(False where no step t+1 exists: the episode ended, or was cut off by truncation).

One core, two named pieces (both 0 is plain P-DQN):

- ``target_penalty`` (beta_1, EneAD): the critic target subtracts beta_1 ||x'(s') - a_{t+1}||^2,
  so the value bootstraps from parameters near those that perturbed perception let the
  policy actually execute;
- ``actor_regulariser`` (beta_2, RP-DQN after Xia et al. 2024): the actor loss adds
  beta_2 ||x(s) - x_t||^2, keeping the actor near the parameters it took.
"""

from __future__ import annotations

import copy

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from torch import nn
from torchrl.objectives import LossModule

MASKED_Q = -1e6  # the value of a lane choice the mask forbids (the authors' constant)


def inverting_gradients(grad: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """Hausknecht and Stone (2016): scale dQ/dx by the room left towards the bound it
    points at, for parameters bounded in [-1, 1]; the step shrinks to 0 at the bound."""
    return torch.where(grad > 0, grad * (1.0 - x) / 2.0, grad * (x + 1.0) / 2.0)


def _flat(params: torch.Tensor) -> torch.Tensor:
    return params.flatten(-2)  # (..., K, P) -> (..., K * P)


class _ActorCriticLoss(LossModule):
    """What P-DQN and P-DDPG share: functional actor and critic with targets, their calls
    under given parameters, the soft target update and the loss TensorDict."""

    actor_network: nn.Module
    value_network: nn.Module
    actor_network_params: TensorDictParams
    value_network_params: TensorDictParams
    target_actor_network_params: TensorDictParams
    target_value_network_params: TensorDictParams

    def __init__(self, actor: nn.Module, critic: nn.Module, gamma: float) -> None:
        super().__init__()
        self.convert_to_functional(actor, "actor_network", create_target_params=True)
        self.convert_to_functional(critic, "value_network", create_target_params=True)
        self.gamma = gamma
        self._bound: dict[tuple[str, str], tuple[tuple[int, ...], nn.Module]] = {}

    def _actor(self, which: str, observation: torch.Tensor) -> torch.Tensor:
        """The actor under parameter set ``which``: online, target or detached (online's
        values outside autograd)."""
        return self._network("actor_network", which)(observation)

    def _critic(self, which: str, observation: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        return self._network("value_network", which)(observation, x)

    def _network(self, network: str, which: str) -> nn.Module:
        """A copy of ``network`` holding parameter set ``which`` itself, bound once: swapping
        the set in per call (tensordict's ``to_module`` context) cost about 0.3 ms a call,
        more than these small networks' arithmetic. The copy holds the very tensors (the
        optimiser's and the soft update's in-place steps reach it) and is bound again if
        they were replaced (a load or a move that made new ones)."""
        prefix = "target_" if which == "target" else ""
        params = getattr(self, f"{prefix}{network}_params")
        pointers = tuple(t.data_ptr() for t in params.values(True, True))
        bound = self._bound.get((network, which))
        if bound is None or bound[0] != pointers:
            module = copy.deepcopy(getattr(self, network))
            (params.detach() if which == "detached" else params).to_module(module)
            bound = self._bound[(network, which)] = (pointers, module)
        return bound[1]

    @torch.no_grad()
    def soft_update(self, tau: float) -> None:
        """theta' <- theta' + tau (theta - theta'), for actor and critic targets."""
        for online, target in (
            (self.actor_network_params, self.target_actor_network_params),
            (self.value_network_params, self.target_value_network_params),
        ):
            torch._foreach_lerp_(
                list(target.values(True, True)), list(online.values(True, True)), tau
            )

    def forward(self, batch: TensorDictBase) -> TensorDict:
        loss_critic, td_error = self.loss_critic(batch)
        return TensorDict(
            {
                "loss_critic": loss_critic,
                "loss_actor": self.loss_actor(batch),
                "td_error_abs": td_error.abs().mean(),
            },
            [],
        )


class PDQNLoss(_ActorCriticLoss):
    """P-DQN (Xiong et al. 2018) with EneAD's and RP-DQN's regularisers as options."""

    def __init__(
        self,
        actor: nn.Module,
        critic: nn.Module,
        *,
        gamma: float,
        target_penalty: float = 0.0,
        actor_regulariser: float = 0.0,
    ) -> None:
        super().__init__(actor, critic, gamma)
        self.beta_1, self.beta_2 = target_penalty, actor_regulariser

    def loss_critic(self, batch: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        s, k, x_t = batch["observation"], batch["lane"], _flat(batch["params"])
        s_next, r = batch["next", "observation"], batch["next", "reward"].squeeze(-1)
        alive = 1.0 - batch["next", "terminated"].squeeze(-1).float()  # not `truncated`
        with torch.no_grad():
            x_next = self._actor("target", s_next)
            q_next = self._critic("target", s_next, x_next)
            q_next = q_next.masked_fill(~batch["next", "action_mask"].bool(), MASKED_Q)
            bootstrap = q_next.max(-1).values
            if self.beta_1:  # EneAD: y = r + gamma (Q' - beta_1 ||x'(s') - a_{t+1}||^2)
                gap = (x_next - _flat(batch["next_executed_params"])).pow(2).sum(-1)
                bootstrap = bootstrap - self.beta_1 * gap * batch["has_next_action"].float()
            y = r + self.gamma * alive * bootstrap
        q = self._critic("online", s, x_t).gather(-1, k.unsqueeze(-1))
        td_error = q.squeeze(-1) - y
        return td_error.pow(2).mean(), td_error.detach()

    def loss_actor(self, batch: TensorDictBase) -> torch.Tensor:
        s = batch["observation"]
        x = self._actor("online", s)
        q = self._critic("detached", s, x).sum(-1)  # sum_k Q(s, k, x)
        (grad,) = torch.autograd.grad(q.sum(), x, retain_graph=True)
        loss = -(inverting_gradients(grad, x.detach()) * x).sum(-1).mean()
        if self.beta_2:  # RP-DQN: stay near the parameters taken
            loss = loss + self.beta_2 * (x - _flat(batch["params"])).pow(2).sum(-1).mean()
        return loss


class PDDPGLoss(_ActorCriticLoss):
    """P-DDPG (Hausknecht and Stone 2016): DDPG on the collapsed action [scores, params].

    critic: y = r + gamma (1 - terminated) Q'(s', mu'(s')); loss (Q(s, a_t) - y)^2
    actor:  -Q(s, mu(s)) through inverting gradients on scores and parameters alike.
    The executed choice is the argmax of the (masked) scores.
    """

    def __init__(self, actor: nn.Module, critic: nn.Module, *, gamma: float) -> None:
        super().__init__(actor, critic, gamma)

    def loss_critic(self, batch: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        s, a_t = batch["observation"], batch["collapsed_action"]
        s_next, r = batch["next", "observation"], batch["next", "reward"].squeeze(-1)
        alive = 1.0 - batch["next", "terminated"].squeeze(-1).float()
        with torch.no_grad():
            a_next = self._actor("target", s_next)
            bootstrap = self._critic("target", s_next, a_next)
            y = r + self.gamma * alive * bootstrap.squeeze(-1)
        td_error = self._critic("online", s, a_t).squeeze(-1) - y
        return td_error.pow(2).mean(), td_error.detach()

    def loss_actor(self, batch: TensorDictBase) -> torch.Tensor:
        s = batch["observation"]
        a = self._actor("online", s)
        q = self._critic("detached", s, a).sum(-1)
        (grad,) = torch.autograd.grad(q.sum(), a, retain_graph=True)
        return -(inverting_gradients(grad, a.detach()) * a).sum(-1).mean()
