"""The networks of the parameterized-action agents (the authors' shapes, hidden width 64).

K discrete choices, each with P continuous parameters in [-1, 1] (EneAD: K = 3 lane
decisions x P = 2, steering and velocity change).
"""

from __future__ import annotations

import torch
from torch import nn


class ParamActor(nn.Module):
    """x(s): all K x P parameters at once, tanh-bounded. Linear-ReLU-Linear-ReLU-Linear-tanh."""

    def __init__(self, observation_size: int, choices: int, params: int, hidden: int = 64):
        super().__init__()
        self.choices, self.params = choices, params
        self.body = nn.Sequential(
            nn.Linear(observation_size, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, choices * params),
        )

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.body(observation))  # (..., K * P)


class ParamCritic(nn.Module):
    """Q(s, x): one value per choice, from the state and every choice's parameters.

    The authors' critic ends in one linear layer over [state features, parameter features],
    which makes Q additive in s and x: the best parameters could then not depend on the
    state (measured: on tests' ParamTarget task its actor stayed at chance). A hidden
    layer after the concatenation lets them interact.
    """

    def __init__(self, observation_size: int, choices: int, params: int, hidden: int = 64):
        super().__init__()
        self.state = nn.Sequential(
            nn.Linear(observation_size, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
        )
        self.action = nn.Sequential(nn.Linear(choices * params, hidden), nn.ReLU())
        self.head = nn.Sequential(
            nn.Linear(2 * hidden, hidden), nn.ReLU(), nn.Linear(hidden, choices)
        )

    def forward(self, observation: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        joint = torch.cat([self.state(observation), self.action(params)], dim=-1)
        return self.head(joint)  # (..., K)


class CollapsedActor(nn.Module):
    """P-DDPG's actor: K choice scores and K x P parameters as one continuous action."""

    def __init__(self, observation_size: int, choices: int, params: int, hidden: int = 64):
        super().__init__()
        self.choices, self.params = choices, params
        self.body = ParamActor(observation_size, 1, choices * (1 + params), hidden).body

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.body(observation))  # (..., K + K * P): scores, then params


class CollapsedCritic(nn.Module):
    """P-DDPG's critic: Q(s, scores, params) -> one value."""

    def __init__(self, observation_size: int, choices: int, params: int, hidden: int = 64):
        super().__init__()
        self.inner = ParamCritic(observation_size, 1, choices * (1 + params), hidden)

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.inner(observation, action)  # (..., 1)
