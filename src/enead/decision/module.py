"""Each agent as a LightningModule: torchrl Collector in, ReplayBuffer, manual optimisation.

One ``training_step`` takes one batch of collected frames (the collector is the "data
loader"), stores its transitions with a_{t+1}, and runs ``updates_per_frame`` gradient
updates per frame: a critic step every update, an actor step every ``actor_delay`` updates,
soft target updates after each. The first ``warmup_frames`` are driven by the rule driver
(and no update runs before ``learn_start`` transitions are stored). Checkpoints hold the
networks, the optimisers, the exploration schedule, the frame count and the replay buffer,
so a killed run resumes where it was.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator
from dataclasses import asdict
from typing import Any

import pytorch_lightning as pl
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torch.utils.data import IterableDataset
from torchrl.data import LazyTensorStorage, ReplayBuffer

from enead.decision.agents import AgentSettings
from enead.decision.agents.losses import PDDPGLoss, PDQNLoss
from enead.decision.agents.networks import (
    CollapsedActor,
    CollapsedCritic,
    ParamActor,
    ParamCritic,
)
from enead.decision.agents.policy import GreedyPolicy, PDDPGPolicy, PDQNPolicy, RandomPolicy
from enead.decision.agents.rule import RuleDriver
from enead.decision.agents.shield import OVERRODE, UnderShield
from enead.decision.observation import OBSERVATION_SIZE

log = logging.getLogger(__name__)

STORED = (
    "observation",
    "action_mask",
    "lane",
    "params",
    "collapsed_action",
    ("next", "observation"),
    ("next", "action_mask"),
    ("next", "reward"),
    ("next", "terminated"),
    "next_executed_params",
    "has_next_action",
)


class NonFiniteError(FloatingPointError):
    """NaN or inf in an observation, a reward or a loss; the message names which and when."""


def check_finite(name: str, value: torch.Tensor, frame: int) -> None:
    if value.is_floating_point() and not torch.isfinite(value).all():
        bad = (~torch.isfinite(value)).nonzero()[0].tolist()
        raise NonFiniteError(
            f"{name} is not finite at frame {frame} (first bad entry at index {bad}); "
            "training stopped"
        )


class _Acting(nn.Module):
    """The collector's policy: the rule driver during warm-up, then the agent's own."""

    def __init__(self, agent: nn.Module | None, rule: nn.Module | None, warmup_frames: int):
        super().__init__()
        self.agent, self.rule, self.warmup_frames = agent, rule, warmup_frames
        self.register_buffer("frames", torch.zeros((), dtype=torch.long))
        self.collapsed = isinstance(agent, PDDPGPolicy)

    @property
    def own(self) -> nn.Module:
        """The agent's own policy (the rule driver for the rule agent), without the warm-up."""
        return self.agent if self.agent is not None else self.rule

    def forward(self, observation, action_mask):
        if self.agent is None or (self.rule is not None and self.frames < self.warmup_frames):
            lane, params = self.rule(observation, action_mask)
            if not self.collapsed:
                return lane, params
            scores = torch.nn.functional.one_hot(lane, params.shape[-2]).float() * 2.0 - 1.0
            return lane, params, torch.cat([scores, params.flatten(-2)], dim=-1)
        return self.agent(observation, action_mask)


class _CollectorStream(IterableDataset):
    """Batches from the collector until the module has seen its total frames.

    When the collector's worker process dies (a simulator crash), the collector is rebuilt
    and collection goes on; the transition waiting for its a_{t+1} is dropped, the event
    logged and counted (``collector_restarts``), at most ``MAX_RESTARTS`` times.
    """

    MAX_RESTARTS = 5

    def __init__(self, module: DecisionModule) -> None:
        self.module = module

    def __iter__(self) -> Iterator[TensorDictBase]:
        module = self.module
        iterator = iter(module.collector())
        while module.frames < module.total_frames:
            try:
                batch = next(iterator)
            except StopIteration:
                return
            except Exception as error:  # a dead worker surfaces as a RuntimeError
                if module.collector_restarts >= self.MAX_RESTARTS:
                    raise
                module.collector_restarts += 1
                log.warning(
                    "collector failed at frame %d (%s): restarting it (%d of at most %d)",
                    module.frames,
                    error,
                    module.collector_restarts,
                    self.MAX_RESTARTS,
                )
                module.restart_collector()
                iterator = iter(module.collector())
                continue
            yield batch


# What a policy file keeps of the module's constructor arguments (the networks' shapes); the
# training budget does not change how the policy acts. The rule driver's scales, where the
# module has one, are kept beside them (``rule_driver``).
POLICY_HPARAMS = ("agent", "observation_size", "choices", "params", "warmup_frames")
LEGACY_RULE_HPARAMS = ("range_m", "accel_scale_mps2")  # policy files before 2026-12-21


def load_policy(path) -> nn.Module:
    """The greedy acting network of a policy file (``policy.pt`` of a decision run):
    ``(observation, action_mask) -> (lane, params[, collapsed])``, in eval mode."""
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"no policy file at {path}: a decision run writes <run dir>/policy.pt "
            "(`python -m enead.train +experiment=decision agent=NAME`)"
        )
    try:
        saved = torch.load(path, map_location="cpu", weights_only=False)
        hparams, state = dict(saved["hparams"]), saved["acting"]
    except Exception as error:  # a truncated or foreign file
        raise ValueError(f"{path} is not an EneAD policy file: {error}") from None
    legacy = {k: hparams.pop(k) for k in LEGACY_RULE_HPARAMS if k in hparams}
    driving = (hparams["observation_size"], hparams["choices"], hparams["params"]) == (
        OBSERVATION_SIZE,
        3,
        2,
    )
    scales = saved.get("rule_driver", legacy if legacy and driving else None)
    rule = None
    if scales is not None:
        from enead.config import validate_node

        settings = validate_node(hparams["agent"], AgentSettings, "decision.agent")
        rule = RuleDriver(settings.rule, params=hparams["params"], **scales)
    module = DecisionModule(
        **hparams,
        total_frames=0,
        frames_per_batch=1,
        updates_per_frame=0.0,
        learn_start=1,
        rule_driver=rule,
    )
    module.acting.load_state_dict(state)
    return GreedyPolicy(module.acting.own).eval()


def _warmup_driver(settings, observation_size, choices, params, rule_driver):
    """The warm-up's (or the rule agent's) driver: see AgentSettings.warmup. ``auto`` is the
    rule driver where the env has one (the driving env), else random actions."""
    from enead.decision.observation import OBSERVATION_SIZE

    key = f"decision.agent{'.warmup' if settings.learns else ''}"
    kind = settings.warmup if settings.learns else "rule"
    if kind == "auto":
        kind = "rule" if rule_driver is not None else "random"
    if kind == "random":
        return RandomPolicy(choices, params)
    if rule_driver is None:
        raise ValueError(
            f"{key}: the rule driver (IDM + MOBIL) is the driving env's, and this run has "
            "none (the driving experiment builds it: enead.decision.experiment.rule_driver); "
            "use decision.agent.warmup=random (or auto)"
        )
    if (observation_size, choices, params) != (OBSERVATION_SIZE, 3, 2):
        raise ValueError(
            f"{key}: the rule driver reads the driving env's observation ({OBSERVATION_SIZE} "
            f"values, 3 choices of 2 parameters); this env has {observation_size} values, "
            f"{choices} choices of {params}: use decision.agent.warmup=random (or auto)"
        )
    return rule_driver


def _as_is(batch):
    return batch  # a collected TensorDict is a batch already


class DecisionModule(pl.LightningModule):
    def __init__(
        self,
        agent: dict[str, Any],
        observation_size: int,
        choices: int,
        params: int,
        *,
        total_frames: int,
        frames_per_batch: int,
        updates_per_frame: float,
        warmup_frames: int,
        learn_start: int,
        rule_driver: RuleDriver | None = None,
        make_collector: Callable[[nn.Module], Any] | None = None,
        shield: Callable[[nn.Module], nn.Module] | None = None,
    ) -> None:
        """``rule_driver``: the env's rule policy (IDM + MOBIL on the driving env, built by
        its experiment), which warms up the replay buffer and is the ``rule`` agent; None on
        an env without one (``warmup: auto`` then acts at random). ``shield``: wraps the
        collector's policy in the safety shield (``Shielded``) to train under it; the
        exported policy stays the network's own."""
        super().__init__()
        self.save_hyperparameters(ignore=["make_collector", "rule_driver", "shield"])
        self.automatic_optimization = False
        from enead.config import validate_node

        self.settings: AgentSettings = validate_node(agent, AgentSettings, "decision.agent")
        s = self.settings
        self.total_frames, self.frames_per_batch = total_frames, frames_per_batch
        self.updates_per_frame, self.learn_start = updates_per_frame, learn_start
        self.make_collector = make_collector
        rule = (
            _warmup_driver(s, observation_size, choices, params, rule_driver)
            if warmup_frames or not (s.learns)
            else None
        )
        self.loss: PDQNLoss | PDDPGLoss | None = None
        agent_policy = None
        exploration = s.exploration.for_run(total_frames)
        if s.parameterized_q:
            actor = ParamActor(observation_size, choices, params, s.hidden)
            critic = ParamCritic(observation_size, choices, params, s.hidden)
            self.loss = PDQNLoss(
                actor,
                critic,
                gamma=s.gamma,
                target_penalty=s.target_penalty,
                actor_regulariser=s.actor_regulariser,
            )
            agent_policy = PDQNPolicy(actor, critic, choices, params, exploration)
        elif s.name == "pddpg":
            actor = CollapsedActor(observation_size, choices, params, s.hidden)
            critic = CollapsedCritic(observation_size, choices, params, s.hidden)
            self.loss = PDDPGLoss(actor, critic, gamma=s.gamma)
            agent_policy = PDDPGPolicy(actor, choices, params, exploration)
        self.acting = _Acting(agent_policy, rule, warmup_frames if s.learns else 0)
        out_keys = ["lane", "params"] + (["collapsed_action"] if s.name == "pddpg" else [])
        collecting = self.acting
        if shield is not None:
            collecting = UnderShield(shield(self.acting), collapsed=self.acting.collapsed)
            out_keys = out_keys + [OVERRODE]
        self.policy = TensorDictModule(
            collecting, in_keys=["observation", "action_mask"], out_keys=out_keys
        )
        self.buffer = ReplayBuffer(
            storage=LazyTensorStorage(s.buffer_size), batch_size=s.batch_size
        )
        self.updates = 0
        self.collector_restarts = 0
        self.shield_overrides = 0  # collected steps whose action the shield changed
        self.training_seconds = 0.0  # over every run that trained this module (resumes add)
        self._pending: TensorDictBase | None = None
        self._episode_return = 0.0
        self._collector = None

    # -- data --------------------------------------------------------------------------------
    @property
    def frames(self) -> int:
        return int(self.acting.frames)

    def collector(self):
        if self._collector is None:
            self._collector = self.make_collector(self.policy)
        return self._collector

    def restart_collector(self) -> None:
        if self._collector is not None:
            try:
                self._collector.shutdown()
            except Exception as error:  # the worker may be gone already
                log.debug("collector shutdown after a failure: %s", error)
        self._collector, self._pending = None, None

    def train_dataloader(self):
        return torch.utils.data.DataLoader(
            _CollectorStream(self), batch_size=None, collate_fn=_as_is
        )

    def transfer_batch_to_device(self, batch, device, dataloader_idx):
        return batch.to(device)

    def transitions(self, batch: TensorDictBase) -> TensorDictBase | None:
        """The batch's transitions that know a_{t+1}; the last one waits for the next batch.

        a_{t+1} is the parameter vector executed at t+1: the environment's
        ``executed_params`` where it reports them, else the policy's parameters at t+1.
        """
        if self._pending is not None:
            batch = torch.cat([self._pending, batch], 0)
        done = batch["next", "done"].squeeze(-1)
        executed = (
            batch["next", "executed_params"]
            if ("next", "executed_params") in batch.keys(True)
            else batch["params"]
        )
        next_executed = torch.zeros_like(executed)
        next_executed[:-1] = executed[1:]
        has_next = ~done
        has_next[-1] = False
        self._pending = None if done[-1] else batch[-1:].clone()
        ready = len(batch) if done[-1] else len(batch) - 1
        batch = batch[:ready].clone(recurse=False)
        batch["next_executed_params"] = next_executed[:ready]
        batch["has_next_action"] = has_next[:ready]
        if "collapsed_action" not in batch.keys():
            batch["collapsed_action"] = torch.zeros(batch.shape + (1,))
        return batch.select(*STORED) if batch.numel() else None

    # -- training ----------------------------------------------------------------------------
    def configure_optimizers(self):
        if self.loss is None:
            return []
        s = self.settings
        return [
            torch.optim.Adam(
                self.loss.actor_network_params.values(True, True), lr=s.lr_actor, foreach=True
            ),
            torch.optim.Adam(
                self.loss.value_network_params.values(True, True), lr=s.lr_critic, foreach=True
            ),
        ]

    def on_train_start(self) -> None:
        self._stop_when_done()

    def _stop_when_done(self) -> None:
        # the frame budget, not an epoch count, ends training: a rerun with a larger budget
        # resumes past the end of the earlier run's epoch
        if self.frames >= self.total_frames:
            self.trainer.should_stop = True

    def training_step(self, batch: TensorDictBase, batch_index: int):
        try:
            return self._train_on(batch)
        finally:
            self._stop_when_done()

    def _train_on(self, batch: TensorDictBase):
        frame = self.frames
        for name in ("observation", ("next", "observation"), ("next", "reward")):
            check_finite(str(name), batch[name], frame)
        self.acting.frames += batch.numel()
        if self.acting.agent is not None:
            self.acting.agent.frames.copy_(self.acting.frames)
        self._log_episodes(batch)
        if OVERRODE in batch.keys():
            overrode = batch[OVERRODE].reshape(-1)
            self.shield_overrides += int(overrode.sum())
            self.log("train/shield_overrides", overrode.float().mean().item())
        stored = self.transitions(batch)
        if stored is not None:
            self.buffer.extend(stored)
        if self.loss is None or len(self.buffer) < max(self.learn_start, self.settings.batch_size):
            return None
        actor_optim, critic_optim = self.optimizers()
        updates = max(1, round(batch.numel() * self.updates_per_frame))
        loss_actor = None
        for _ in range(updates):
            sample = self.buffer.sample()
            loss_critic, td_error = self.loss.loss_critic(sample)
            check_finite("loss_critic", loss_critic, self.frames)
            critic_optim.zero_grad()
            self.manual_backward(loss_critic)
            self.clip_gradients(critic_optim, self.settings.grad_clip, "norm")
            critic_optim.step()
            self.updates += 1
            if self.updates % self.settings.actor_delay == 0:
                loss_actor = self.loss.loss_actor(sample)
                check_finite("loss_actor", loss_actor, self.frames)
                actor_optim.zero_grad()
                self.manual_backward(loss_actor)
                self.clip_gradients(actor_optim, self.settings.grad_clip, "norm")
                actor_optim.step()
            self.loss.soft_update(self.settings.tau)
        # logged once per collected batch: Lightning's log() costs about a millisecond
        self.log("train/loss_critic", loss_critic.item(), prog_bar=True)
        self.log("train/td_error_abs", td_error.abs().mean().item())
        if loss_actor is not None:
            self.log("train/loss_actor", loss_actor.item())
        self.log("train/epsilon", self.acting.agent.epsilon())
        self.log("train/frames", float(self.frames), prog_bar=True)
        return None

    def _log_episodes(self, batch: TensorDictBase) -> None:
        """Mean return and collision share of the episodes that ended in this batch."""
        rewards = batch["next", "reward"].reshape(-1).tolist()
        done = batch["next", "done"].reshape(-1).tolist()
        terminated = batch["next", "terminated"].reshape(-1).tolist()
        returns, crashes = [], []
        for reward, end, crash in zip(rewards, done, terminated, strict=True):
            self._episode_return += reward
            if end:
                returns.append(self._episode_return)
                crashes.append(float(crash))
                self._episode_return = 0.0
        if returns:
            self.log("train/episode_return", sum(returns) / len(returns))
            self.log("train/episode_terminated", sum(crashes) / len(crashes))

    # -- checkpoints -------------------------------------------------------------------------
    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint["replay_buffer"] = self.buffer.state_dict()
        checkpoint["updates"] = self.updates
        checkpoint["collector_restarts"] = self.collector_restarts
        checkpoint["shield_overrides"] = self.shield_overrides
        checkpoint["training_seconds"] = self.training_seconds
        checkpoint["settings"] = asdict(self.settings)

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        if "replay_buffer" in checkpoint:
            self.buffer.load_state_dict(checkpoint["replay_buffer"])
        self.updates = int(checkpoint.get("updates", 0))
        self.collector_restarts = int(checkpoint.get("collector_restarts", 0))
        self.shield_overrides = int(checkpoint.get("shield_overrides", 0))
        self.training_seconds = float(checkpoint.get("training_seconds", 0.0))

    def resume_from(self, path) -> None:
        """Networks, targets, frame count, updates, replay buffer and optimiser states of a
        checkpoint; training then goes on to this module's frame budget.

        Restored here rather than through ``Trainer.fit(ckpt_path=...)``: the budget is
        frames, not Lightning's epochs and steps, so only the module's own state matters.
        """
        checkpoint = torch.load(path, map_location="cpu", weights_only=False)
        self.load_state_dict(checkpoint["state_dict"])
        self.on_load_checkpoint(checkpoint)
        self._optimizer_states = checkpoint.get("optimizer_states")
        log.info("resuming from %s at frame %d (%d updates)", path, self.frames, self.updates)

    def on_fit_start(self) -> None:
        states = getattr(self, "_optimizer_states", None)
        if states:
            optimizers = self.optimizers()
            optimizers = optimizers if isinstance(optimizers, list) else [optimizers]
            for optimizer, state in zip(optimizers, states, strict=True):
                optimizer.load_state_dict(state)
            self._optimizer_states = None

    def teardown(self, stage: str) -> None:
        if self._collector is not None:
            self._collector.shutdown()
            self._collector = None

    # -- the trained policy, on its own -------------------------------------------------------
    def export_policy(self, path) -> None:
        """Write the greedy policy (constructor arguments + acting weights, no replay buffer
        or optimiser state: a few hundred kB) for :func:`load_policy`."""
        import os

        hparams = {k: v for k, v in self.hparams.items() if k in POLICY_HPARAMS}
        saved = {"format": 1, "hparams": hparams, "acting": self.acting.state_dict()}
        rule = self.acting.rule
        if isinstance(rule, RuleDriver):
            saved["rule_driver"] = {"range_m": rule.range_m, "accel_scale_mps2": rule.accel_scale}
        tmp = f"{path}.tmp"
        torch.save(saved, tmp)
        os.replace(tmp, path)

    # -- acting without exploration ---------------------------------------------------------
    @torch.no_grad()
    def act(self, observation, action_mask) -> tuple[int, Any]:
        """The greedy action for one observation (evaluation)."""
        out = GreedyPolicy(self.acting.own)(
            torch.as_tensor(observation, dtype=torch.float32), torch.as_tensor(action_mask)
        )
        return int(out[0]), out[1].numpy()
