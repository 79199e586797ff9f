"""Acting: greedy choices, exploration, and the rule-based driver, as torchrl policies.

A policy reads ``observation`` and ``action_mask`` and writes ``lane`` and ``params`` (the
Dict action's keys under torchrl's GymWrapper). Under torchrl's DETERMINISTIC exploration
type (evaluation) it acts greedily; otherwise (collection) it explores: epsilon-greedy on the
lane choice among the allowed ones, Gaussian noise on the parameters, both annealed
linearly over ``anneal_frames`` frames (by default a third of the training's frames: 50,000
of the driving agents' 150,000). The noise is one std per parameter, or one for all of them
(so a task with another parameter count needs no new list).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import torch
from torch import nn
from torchrl.envs.utils import ExplorationType, exploration_type

from enead.config.schemas import spec
from enead.decision.agents.losses import MASKED_Q


@dataclass
class ExplorationSettings:
    epsilon_start: float = spec(0.5, help="lane-choice epsilon at the start", min=0.0, max=1.0)
    epsilon_end: float = spec(0.02, help="lane-choice epsilon after annealing", min=0.0, max=1.0)
    noise_start: list[float] = spec(
        [0.3, 0.5],
        help="parameter noise std at the start: one per parameter (the driving env's: "
        "steering, velocity) or one for every parameter",
        min=0.0,
    )
    noise_end: list[float] = spec(
        [0.05, 0.1], help="parameter noise std after annealing (as noise_start)", min=0
    )
    anneal_frames: int | None = spec(
        None, help="frames over which both anneal (null: a third of the training's)", min=1
    )

    def for_run(self, total_frames: int) -> ExplorationSettings:
        """These settings with ``anneal_frames`` resolved for a run of ``total_frames``."""
        if self.anneal_frames is not None:
            return self
        return replace(self, anneal_frames=max(1, total_frames // ANNEAL_SHARE))


ANNEAL_SHARE = 3  # the default annealing: the first third of the training's frames


def _per_parameter(stds: list[float], params: int, key: str) -> torch.Tensor:
    if len(stds) not in (1, params):
        raise ValueError(
            f"decision.agent.exploration.{key} = {stds}: give one std for every parameter "
            f"or one per parameter (this env has {params})"
        )
    return torch.tensor(stds, dtype=torch.float32).expand(params).clone()


def _random_allowed(mask: torch.Tensor) -> torch.Tensor:
    """A uniformly drawn allowed choice per row of ``mask`` (..., K)."""
    weights = mask.float() + 1e-12
    flat = weights.reshape(-1, weights.shape[-1])
    return torch.multinomial(flat, 1).reshape(mask.shape[:-1])


def masked_argmax(q: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    return q.masked_fill(~mask.bool(), MASKED_Q).argmax(-1)


class _Exploring(nn.Module):
    def __init__(self, exploration: ExplorationSettings, params: int) -> None:
        super().__init__()
        if exploration.anneal_frames is None:
            raise ValueError("exploration.anneal_frames unresolved: use for_run(total_frames)")
        self.exploration = exploration
        self.register_buffer("frames", torch.zeros((), dtype=torch.long))
        self._noise_start = _per_parameter(exploration.noise_start, params, "noise_start")
        self._noise_end = _per_parameter(exploration.noise_end, params, "noise_end")

    def progress(self) -> float:
        return min(1.0, float(self.frames) / self.exploration.anneal_frames)

    def epsilon(self) -> float:
        e, p = self.exploration, self.progress()
        return e.epsilon_start + p * (e.epsilon_end - e.epsilon_start)

    def noise_std(self) -> torch.Tensor:
        p = self.progress()
        return self._noise_start + p * (self._noise_end - self._noise_start)

    @staticmethod
    def exploring() -> bool:
        return exploration_type() not in (ExplorationType.DETERMINISTIC, ExplorationType.MODE)

    def explore(
        self, lane: torch.Tensor, params: torch.Tensor, mask: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        if not self.exploring():
            return lane, params
        random = torch.rand(lane.shape) < self.epsilon()
        lane = torch.where(random, _random_allowed(mask), lane)
        params = (params + torch.randn_like(params) * self.noise_std()).clamp(-1.0, 1.0)
        return lane, params


class PDQNPolicy(_Exploring):
    """k* = argmax_k Q(s, k, x(s)) over the allowed k; parameters x(s) (K x P)."""

    def __init__(self, actor, critic, choices, params, exploration) -> None:
        super().__init__(exploration, params)
        self.actor, self.critic, self.choices, self.params = actor, critic, choices, params

    @torch.no_grad()
    def forward(self, observation: torch.Tensor, action_mask: torch.Tensor):
        x = self.actor(observation)
        lane = masked_argmax(self.critic(observation, x), action_mask)
        params = x.unflatten(-1, (self.choices, self.params))
        return self.explore(lane, params, action_mask)


class PDDPGPolicy(_Exploring):
    """The collapsed action [scores, params]; k* = argmax of the allowed scores.

    It explores on the collapsed action itself, so the stored action is the executed one:
    with probability epsilon a uniform random action, otherwise Gaussian noise (the
    steering std on the scores).
    """

    def __init__(self, actor, choices, params, exploration) -> None:
        super().__init__(exploration, params)
        self.actor, self.choices, self.params = actor, choices, params

    @torch.no_grad()
    def forward(self, observation: torch.Tensor, action_mask: torch.Tensor):
        action = self.actor(observation)
        if self.exploring():
            std = self.noise_std()
            per_output = torch.cat([std[:1].expand(self.choices), std.repeat(self.choices)])
            noisy = (action + torch.randn_like(action) * per_output).clamp(-1.0, 1.0)
            random = torch.rand(action.shape[:-1] + (1,)) < self.epsilon()
            action = torch.where(random, torch.rand_like(action) * 2.0 - 1.0, noisy)
        scores, flat = action[..., : self.choices], action[..., self.choices :]
        lane = masked_argmax(scores, action_mask)
        return lane, flat.unflatten(-1, (self.choices, self.params)), action


class RandomPolicy(nn.Module):
    """Uniformly random allowed choices and parameters: the warm-up on envs without a rule
    driver (what cleanrl and torchrl's recipes do before learning starts)."""

    def __init__(self, choices: int, params: int) -> None:
        super().__init__()
        self.choices, self.params = choices, params

    @torch.no_grad()
    def forward(self, observation: torch.Tensor, action_mask: torch.Tensor):
        lane = _random_allowed(action_mask)
        params = torch.rand(lane.shape + (self.choices, self.params)) * 2.0 - 1.0
        return lane, params


class GreedyPolicy(nn.Module):
    """A policy acting greedily whatever exploration type its caller is under (a loaded
    policy's contract: the same observation, the same action)."""

    def __init__(self, policy: nn.Module) -> None:
        super().__init__()
        self.policy = policy

    @torch.no_grad()
    def forward(self, observation: torch.Tensor, action_mask: torch.Tensor):
        from torchrl.envs.utils import set_exploration_type

        with set_exploration_type(ExplorationType.DETERMINISTIC):
            return self.policy(observation, action_mask)
