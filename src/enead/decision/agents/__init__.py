"""The agents: P-DQN, its regularised variants (RP-DQN, EneAD), P-DDPG and the rule driver.

They work on any gymnasium environment whose action space is ``Dict(lane=Discrete(K),
params=Box(-1, 1, (K, P)))`` and whose observation is a Box or a ``Dict(observation=Box,
action_mask=MultiBinary(K))`` (see docs/decision.md). The variants differ by named pieces of
one loss (enead.decision.agents.losses) chosen here, per agent.
"""

from __future__ import annotations

from dataclasses import dataclass

from enead.config.schemas import spec
from enead.decision.agents.policy import ExplorationSettings
from enead.decision.agents.rule import RuleSettings

AGENTS = ("enead", "pdqn", "rpdqn", "pddpg", "rule")


@dataclass
class AgentSettings:
    name: str = spec("enead", help="which agent", choices=list(AGENTS))
    hidden: int = spec(64, help="hidden width of actor and critic", min=4, max=4096)
    gamma: float = spec(0.9, help="discount", min=0.0, max=1.0)
    tau: float = spec(0.01, help="soft target update rate", exclusive_min=0.0, max=1.0)
    lr_actor: float = spec(1e-3, help="Adam learning rate of the actor", exclusive_min=0.0)
    lr_critic: float = spec(1e-3, help="Adam learning rate of the critic", exclusive_min=0.0)
    batch_size: int = spec(128, help="replay minibatch", min=1)
    buffer_size: int = spec(160_000, help="replay capacity (transitions)", min=1)
    actor_delay: int = spec(2, help="critic steps per actor step (delayed actor)", min=1)
    grad_clip: float = spec(10.0, help="gradient norm clip", exclusive_min=0.0)
    target_penalty: float = spec(
        0.0, help="beta_1 of EneAD's critic-target regulariser (0 = off)", min=0.0
    )
    actor_regulariser: float = spec(
        0.0, help="beta_2 of RP-DQN's actor regulariser (0 = off)", min=0.0
    )
    exploration: ExplorationSettings = spec(ExplorationSettings(), help="exploration")
    rule: RuleSettings = spec(RuleSettings(), help="the rule driver (warm-up and baseline)")
    warmup: str = spec(
        "auto",
        help="who drives the warm-up frames: the rule driver (the driving env's, built by "
        "its experiment and given to the agent), uniformly random allowed actions (any env), "
        "or auto: the rule driver where the env has one, random elsewhere",
        choices=["auto", "rule", "random"],
    )

    def __post_init__(self) -> None:
        if self.name == "pddpg" and (self.target_penalty or self.actor_regulariser):
            raise ValueError(
                "agent pddpg has no P-DQN regularisers: set target_penalty and "
                "actor_regulariser to 0"
            )

    @property
    def learns(self) -> bool:
        return self.name != "rule"

    @property
    def parameterized_q(self) -> bool:
        """P-DQN family (one Q per choice) rather than P-DDPG's collapsed action."""
        return self.name in ("enead", "pdqn", "rpdqn")
