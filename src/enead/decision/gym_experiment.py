"""Experiment ``decision_gym``: an agent of the decision stage on any gymnasium environment.

``python -m enead.train +experiment=decision_gym agent=pdqn decision.env_id=ID`` trains
P-DQN, RP-DQN, EneAD or P-DDPG (``agent=``, the decision stage's config group and
LightningModule) on a registered gymnasium id whose actions are
``Dict(lane=Discrete(K), params=Box(-1, 1, (K, P)))`` (``module:Id`` imports ``module``
first, gymnasium's own rule; the default is ``enead/ParamTarget-v0``). The warm-up acts with
random allowed actions, the exploration noise takes one std for every parameter and anneals
over a third of the frames, training episode returns are logged (CSV and TensorBoard), and
the greedy policy is evaluated every ``eval_every_frames`` frames and at the end on
``eval_episodes`` episodes seeded ``eval_seed + i``: the same episodes for every agent and
training seed, so two runs pair episode by episode. metrics.json holds the final mean
return with its 95 % bootstrap interval, each final episode, the evaluations along the way
and the training summary; beside it policy.pt (enead.decision.module.load_policy) and
learning.png. Rerunning in the same output directory resumes from the last checkpoint.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytorch_lightning as pl
import torch

from enead.config.schemas import spec
from enead.decision import PARAM_TARGET_ID
from enead.decision.agents import AgentSettings
from enead.decision.training import TrainingSettings, decision_module, train_module
from enead.utils.run import RunContext
from enead.utils.stats import mean_ci95

log = logging.getLogger(__name__)

CONFIG_KEY = "decision"  # the agent/ group writes decision.agent, as for the driving env
CI_SIZES_KEY = "decision_gym"  # conf/smoke/ci.yaml


@dataclass
class Settings:
    env_id: str = spec(
        PARAM_TARGET_ID,
        help="a registered gymnasium id ('module:Id' imports module first) with actions "
        "Dict(lane=Discrete(K), params=Box(-1, 1, (K, P)))",
    )
    env_kwargs: dict[str, Any] = spec({}, help="keyword arguments of gym.make(env_id, ...)")
    agent: AgentSettings = spec(AgentSettings(), help="the agent (config group agent/)")
    training: TrainingSettings = spec(TrainingSettings(), help="the training budget")
    eval_every_frames: int = spec(
        0, help="frames between greedy evaluations while training (0 = at the end only)", min=0
    )
    eval_episodes: int = spec(200, help="greedy episodes per evaluation", min=1)
    eval_seed: int = spec(
        1_000_000, help="seed of the first evaluation episode (episode i: eval_seed + i)", min=0
    )
    eval_max_steps: int = spec(
        100_000, help="steps after which an evaluation episode is cut (no time limit)", min=1
    )
    threads: int = spec(1, help="torch CPU threads of the learner", min=1, max=64)

    def __post_init__(self) -> None:
        from enead.decision.wrappers import check_spaces

        if self.training.shield:
            raise ValueError(
                f"decision.training.shield = {self.training.shield}: the safety shield reads "
                "the driving env's observation, so an agent trains on another env unshielded "
                "(allowed: [])"
            )
        try:
            gym.spec(self.env_id)
        except Exception as error:  # unknown id, or a module:Id whose module does not import
            known = sorted(i for i in gym.registry if i.startswith("enead/"))
            raise ValueError(
                f"env_id = {self.env_id!r} is not a registered gymnasium id ({error}); "
                f"EneAD registers {known}; another package's env: 'module:Id'"
            ) from None
        env = make_env(self.env_id, self.env_kwargs)
        try:
            check_spaces(env)  # a clear message before any training
        finally:
            env.close()


def make_env(env_id: str, env_kwargs: dict[str, Any]) -> gym.Env:
    try:
        return gym.make(env_id, **env_kwargs)
    except TypeError as error:  # a keyword the env does not take
        raise ValueError(f"env_kwargs = {env_kwargs}: gym.make({env_id!r}) says {error}") from None


class GymFactory:
    """A picklable maker of the torchrl training environment (also for a worker process)."""

    def __init__(self, env_id: str, env_kwargs: dict[str, Any], seed: int) -> None:
        self.env_id, self.env_kwargs, self.seed = env_id, dict(env_kwargs), seed

    def make(self):
        """The seeded torchrl env, in this process (the learner keeps its thread count)."""
        from enead.decision.wrappers import to_torchrl

        env = to_torchrl(make_env(self.env_id, self.env_kwargs))
        env.set_seed(self.seed)
        return env

    def __call__(self):  # in a collector's worker process: one thread
        torch.set_num_threads(1)
        return self.make()


def greedy_episodes(
    acting, make: Callable[[], gym.Env], episodes: int, first_seed: int, max_steps: int
) -> list[dict[str, Any]]:
    """``episodes`` greedy episodes, episode i reset with seed ``first_seed + i``."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from enead.decision.wrappers import prepare

    env = prepare(make())
    out = []
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for index in range(episodes):
            observation, _ = env.reset(seed=first_seed + index)
            total, steps, terminated, truncated = 0.0, 0, False, False
            while not (terminated or truncated or steps >= max_steps):
                lane, params = acting(
                    torch.as_tensor(observation["observation"], dtype=torch.float32),
                    torch.as_tensor(observation["action_mask"]),
                )[:2]
                action = {"lane": int(lane), "params": params.numpy()}
                observation, reward, terminated, truncated, _ = env.step(action)
                total, steps = total + float(reward), steps + 1
            out.append(
                {
                    "episode": index,
                    "seed": first_seed + index,
                    "return": total,
                    "steps": steps,
                    "terminated": bool(terminated),
                    "cut": not (terminated or truncated),
                }
            )
    env.close()
    return out


def mean_interval(values: list[float], seed: int = 0) -> list[float | None]:
    """The 95 % BCa bootstrap interval of the mean return ([v, v] for one episode)."""
    if not values:
        return [None, None]
    interval = mean_ci95(
        values, random_state=np.random.default_rng(seed), method="BCa", resamples=4999
    )
    return interval if interval is not None else [float(values[0])] * 2


def summary(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    returns = [e["return"] for e in episodes]
    return {
        "return_mean": float(np.mean(returns)),
        "return_ci95": mean_interval(returns),
        "episodes": len(episodes),
        "steps_mean": float(np.mean([e["steps"] for e in episodes])),
    }


class GreedyEvaluation(pl.Callback):
    """The evaluation hook: every ``every_frames`` frames, the greedy policy's summary over
    the fixed evaluation episodes, logged as ``eval/return_mean`` and kept in ``history``
    (the evaluations of this process: a resumed run keeps those after its resume)."""

    def __init__(self, evaluate: Callable[[Any], list[dict[str, Any]]], every_frames: int):
        self.evaluate, self.every_frames = evaluate, every_frames
        self.history: list[dict[str, Any]] = []
        self.next_at = every_frames

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        frames = pl_module.frames
        if not self.every_frames or frames < self.next_at or frames >= pl_module.total_frames:
            return  # (the run's final evaluation follows training)
        entry = {"frames": pl_module.frames, **summary(self.evaluate(pl_module.acting.own))}
        self.history.append(entry)
        pl_module.log("eval/return_mean", entry["return_mean"])
        log.info("frame %d: greedy return %.3f", entry["frames"], entry["return_mean"])
        self.next_at = (pl_module.frames // self.every_frames + 1) * self.every_frames


def build_module(settings: Settings, seed: int):
    from torchrl.collectors import Collector

    from enead.decision.wrappers import check_spaces, process_collector

    probe = make_env(settings.env_id, settings.env_kwargs)
    spaces = check_spaces(probe)
    probe.close()
    factory = GymFactory(settings.env_id, settings.env_kwargs, seed)
    t = settings.training

    def make_collector(policy):
        if t.collector_process:
            return process_collector(factory, policy, t.frames_per_batch)
        return Collector(factory.make(), policy, frames_per_batch=t.frames_per_batch)

    return decision_module(settings.agent, spaces, t, make_collector)


def _plot(output_dir: Path, history: list[dict[str, Any]], final: dict[str, Any], title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = history + [final]
    frames = [p["frames"] for p in points]
    means = [p["return_mean"] for p in points]
    low, high = zip(*(p["return_ci95"] for p in points), strict=True)  # episodes >= 1
    figure, axis = plt.subplots(figsize=(6, 3.6))
    axis.fill_between(frames, low, high, alpha=0.25, label="95 % interval")
    axis.plot(frames, means, "o-", label="greedy mean return")
    axis.set_xlabel("training frames")
    axis.set_ylabel(f"return ({final['episodes']} episodes)")
    axis.set_title(title)
    axis.legend()
    figure.tight_layout()
    figure.savefig(output_dir / "learning.png", dpi=120)
    plt.close(figure)


def run(context: RunContext, settings: Settings) -> dict[str, Any]:
    torch.set_num_threads(settings.threads)
    module = build_module(settings, context.seed)

    def evaluate(acting) -> list[dict[str, Any]]:
        return greedy_episodes(
            acting,
            lambda: make_env(settings.env_id, settings.env_kwargs),
            settings.eval_episodes,
            settings.eval_seed,
            settings.eval_max_steps,
        )

    hook = GreedyEvaluation(evaluate, settings.eval_every_frames)
    label = f"{settings.agent.name} on {settings.env_id}"
    trained = train_module(module, context, settings.training, label=label, callbacks=(hook,))
    module.export_policy(context.output_dir / "policy.pt")
    episodes = evaluate(module.acting.own)
    final = {"frames": module.frames, **summary(episodes)}
    log.info("greedy return %.3f, 95 %% interval %s", final["return_mean"], final["return_ci95"])
    _plot(context.output_dir, hook.history, final, label)
    return {
        "agent": settings.agent.name,
        "env_id": settings.env_id,
        "env_kwargs": settings.env_kwargs,
        "exploration": asdict(module.acting.agent.exploration),  # anneal_frames resolved
        "training": trained,
        "test": final,
        "evaluations": hook.history,
        "episodes": episodes,
    }
