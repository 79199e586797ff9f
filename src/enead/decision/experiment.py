"""Experiment ``decision``: train an agent on the train routes, evaluate it on the test routes.

``python -m enead.train +experiment=decision agent=enead|pdqn|rpdqn|pddpg|rule`` trains the
agent (LightningModule, torchrl Collector and ReplayBuffer) on perturbed perception, then
drives every test route once with the greedy policy (in ``eval_workers`` processes: libsumo
holds one simulation per process) and writes metrics.json: the driving metrics overall and
per density band (enead.decision.metrics), every test episode, and the training summary;
plus training curves (CSV and TensorBoard logs, ``decision.png``). Rerunning in the same
output directory resumes from the last checkpoint.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from enead.config.schemas import spec
from enead.decision.agents import AgentSettings
from enead.decision.agents.shield import Shielded, ShieldSettings
from enead.decision.env import DrivingEnv, EnvSettings
from enead.decision.metrics import aggregate, without_scored_boxes
from enead.decision.route_plan import RoutePlan
from enead.decision.training import TrainingSettings, decision_module, train_module
from enead.utils.progress import Progress
from enead.utils.run import RunContext

log = logging.getLogger(__name__)

CONFIG_KEY = "decision"


@dataclass
class Settings:
    env: EnvSettings = spec(EnvSettings(), help="the driving environment")
    agent: AgentSettings = spec(AgentSettings(), help="the agent (config group agent/)")
    training: TrainingSettings = spec(TrainingSettings(), help="the training budget")
    eval_episodes: int = spec(0, help="test routes driven (0 = every test route)", min=0)
    eval_workers: int = spec(2, help="processes driving the test routes", min=1, max=64)
    eval_ground_truth: bool = spec(
        True,
        help="drive the test routes once more on ground-truth perception (test_ground_truth): "
        "what the perception errors cost the trained agent",
    )
    eval_shielded: bool = spec(
        True,
        help="drive the test routes once more under the safety shield (test_shielded; "
        "enead.decision.agents.shield): what the shield changes for the trained agent",
    )
    shield: ShieldSettings = spec(ShieldSettings(), help="the safety shield's settings")
    threads: int = spec(1, help="torch CPU threads of the learner", min=1, max=64)


def _make_env(
    settings: EnvSettings, split: str, shared: dict, cache_dir, level_source=None
) -> DrivingEnv:
    """The env of ``split``; its routes, their levels and configurations planned here (read
    from the levels artefact and the dictionary the run's inputs name) and injected."""
    plan = RoutePlan.build(
        settings,
        split,
        world=shared["world"],
        energy=shared["energy"],
        zoo=shared["perception"],
        cache_dir=cache_dir,
        levels=shared.get("levels"),
        source_levels=getattr(level_source, "levels", None),
    )
    return DrivingEnv(
        settings,
        split=split,
        world=shared["world"],
        energy=shared["energy"],
        zoo=shared["perception"],
        device=shared["device"],
        cache_dir=cache_dir,
        level_source=level_source,
        plan=plan,
    )


def _env(settings: EnvSettings, split: str, context: RunContext) -> DrivingEnv:
    return _make_env(settings, split, context.shared, context.cfg.paths.cache_dir)


class EnvFactory:
    """A picklable maker of the torchrl training environment, for a worker process."""

    def __init__(self, settings: EnvSettings, context: RunContext) -> None:
        self.settings = settings
        self.shared = {
            k: context.shared[k] for k in ("world", "energy", "perception", "device", "levels")
        }
        self.cache_dir = str(context.cfg.paths.cache_dir)
        self.seed = context.seed

    def __call__(self):
        from enead.decision.wrappers import to_torchrl

        torch.set_num_threads(1)
        env = _make_env(self.settings, "train", self.shared, self.cache_dir)
        wrapped = to_torchrl(env)
        wrapped.set_seed(self.seed)
        return wrapped


def build_module(settings: Settings, context: RunContext):
    from torchrl.collectors import Collector

    from enead.decision.wrappers import check_spaces, process_collector, to_torchrl

    probe = _env(settings.env, "train", context)
    observation_size, choices, params = check_spaces(probe)
    probe.close()
    seed = context.seed

    def make_collector(policy):
        frames_per_batch = settings.training.frames_per_batch
        if not settings.training.collector_process:
            env = to_torchrl(_env(settings.env, "train", context))
            env.set_seed(seed)
            return Collector(env, policy, frames_per_batch=frames_per_batch)
        # the environment steps in its own process (libsumo: one simulation per process)
        # while this one learns, with the learner's weights as they change
        return process_collector(EnvFactory(settings.env, context), policy, frames_per_batch)

    return decision_module(
        settings.agent,
        (observation_size, choices, params),
        settings.training,
        make_collector,
        rule_driver(settings, context),
        shield=training_shield(settings, context),
    )


def training_shield(settings: Settings, context: RunContext):
    """What wraps the collector's policy in the shield's ``decision.training.shield`` checks
    (``decision.shield``'s thresholds); None when training is unshielded (the paper's)."""
    checks = settings.training.shield
    if not checks:
        return None
    shield = settings.shield.only(checks)
    range_m = context.shared["world"].sensor.range_m
    return lambda acting: Shielded(acting, shield, range_m, settings.env.accel_scale_mps2)


def rule_driver(settings: Settings, context: RunContext):
    """The driving env's rule policy (IDM + MOBIL): the warm-up's driver and the ``rule``
    agent, reading the observation with the sensor's range and acting at the env's
    acceleration scale."""
    from enead.decision.agents.rule import RuleDriver

    return RuleDriver(
        settings.agent.rule,
        range_m=context.shared["world"].sensor.range_m,
        accel_scale_mps2=settings.env.accel_scale_mps2,
    )


# -- evaluation ---------------------------------------------------------------------------
_eval_env: DrivingEnv | None = None


def _drive(acting, env: DrivingEnv, route: int, seed: int) -> dict[str, Any]:
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    observation, _ = env.reset(seed=seed, options={"route": route})
    done = False
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        while not done:
            out = acting(
                torch.as_tensor(observation["observation"]),
                torch.as_tensor(observation["action_mask"]),
            )
            action = {"lane": int(out[0]), "params": out[1].numpy()}
            observation, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
    return info["episode"]


def _init_eval(arguments: tuple) -> None:
    global _eval_env
    settings, split, shared, cache_dir, make_level_source = arguments
    torch.set_num_threads(1)
    source = make_level_source() if make_level_source is not None else None
    _eval_env = _make_env(settings, split, shared, cache_dir, source)


def _eval_route(job: tuple) -> dict[str, Any]:
    acting, route, seed = job
    return _drive(acting, _eval_env, route, seed)


# Seeds of an episode's own randomness (perception noise; SUMO's traffic is the route's):
# repeat 0 uses the route index, so one repeat is the decision stage's own evaluation.
REPEAT_SEED_STRIDE = 10_007


def evaluate(
    acting,
    env_settings: EnvSettings,
    context: RunContext,
    *,
    episodes: int = 0,
    workers: int = 2,
    repeats: int = 1,
    make_level_source=None,
) -> list[dict[str, Any]]:
    """Drive each test route ``repeats`` times, greedily, with fixed seeds (route index +
    repeat x REPEAT_SEED_STRIDE); the first ``episodes`` routes only when it is > 0.
    ``make_level_source``: a picklable maker of the env's level source (built once per
    worker process)."""
    arguments = (
        env_settings,
        "test",
        {k: context.shared[k] for k in ("world", "energy", "perception", "device", "levels")},
        context.cfg.paths.cache_dir,
        make_level_source,
    )
    from enead.world.scenario import draw_scenarios

    drawn = draw_scenarios(context.shared["world"], env_settings.routes, env_settings.route_seed)
    routes = list(range(sum(r.split == "test" for r in drawn)))  # the env's test routes
    if episodes:
        routes = routes[:episodes]
    jobs = [(acting.eval(), r, r + k * REPEAT_SEED_STRIDE) for k in range(repeats) for r in routes]
    started = time.perf_counter()
    with Progress(len(jobs), "test episodes", "episodes", bar=False) as progress:
        if workers <= 1 or len(jobs) < 2:
            _init_eval(arguments)
            results = _counted(map(_eval_route, jobs), progress)
            _eval_env.close()
        else:
            from concurrent.futures import ProcessPoolExecutor
            from multiprocessing import get_context

            with ProcessPoolExecutor(
                min(workers, len(jobs)),
                mp_context=get_context("spawn"),
                initializer=_init_eval,
                initargs=(arguments,),
            ) as pool:
                results = _counted(pool.map(_eval_route, jobs), progress)
    for job, result in zip(jobs, results, strict=True):
        result["seed"] = job[2]
    log.info("drove %d test episodes in %.1f s", len(jobs), time.perf_counter() - started)
    return results


def _counted(results, progress: Progress) -> list[dict[str, Any]]:
    """The episodes in order, each counted on ``progress`` as it arrives."""
    done = []
    for result in results:
        done.append(result)
        progress.advance()
    return done


def _plot(output_dir: Path, result: dict[str, Any]) -> None:
    import csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves: dict[str, list[tuple[float, float]]] = {}
    logs = sorted((output_dir / "logs").glob("version_*/metrics.csv"))
    if logs:
        with open(logs[-1]) as stream:
            for row in csv.DictReader(stream):
                for key in ("train/episode_return", "train/loss_critic"):
                    if row.get(key):
                        curves.setdefault(key, []).append((float(row["step"]), float(row[key])))
    bands = result["test"]["bands"]
    figure, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for axis, key in zip(axes[:2], ("train/episode_return", "train/loss_critic"), strict=True):
        points = curves.get(key, [])
        if points:
            steps, values = zip(*points, strict=True)
            axis.plot(steps, values, ".", ms=2, alpha=0.5)
            if len(values) >= 10:
                window = max(1, len(values) // 20)
                smooth = np.convolve(values, np.ones(window) / window, mode="valid")
                axis.plot(steps[window - 1 :], smooth, "-")
        axis.set_title(key.split("/")[1].replace("_", " "))
        axis.set_xlabel("optimizer step")
    names = list(bands)
    for offset, metric in enumerate(("ttc_r", "ac", "dec")):
        axes[2].bar(
            np.arange(len(names)) + 0.27 * (offset - 1),
            [bands[n][metric] for n in names],
            width=0.27,
            label=metric.upper().replace("_", "-"),
        )
    axes[2].set_xticks(range(len(names)), names)
    axes[2].set_title(f"test routes ({result['agent']}, emulated perception)")
    axes[2].legend()
    figure.tight_layout()
    figure.savefig(output_dir / "decision.png", dpi=120)
    plt.close(figure)


def _drive_again(
    acting, env: EnvSettings, settings: Settings, context: RunContext
) -> dict[str, Any]:
    """The test routes driven once more (another env or policy), aggregated as `test`, with
    the collided routes and the episodes (paired with `episodes` by route)."""
    drives = evaluate(
        acting, env, context, episodes=settings.eval_episodes, workers=settings.eval_workers
    )
    return {
        **aggregate(drives, context.shared["device"]),
        "collided_routes": [e["route"] for e in drives if e["collided"]],
        "episodes": without_scored_boxes(drives),
    }


def run(context: RunContext, settings: Settings) -> dict[str, Any]:
    torch.set_num_threads(settings.threads)
    module = build_module(settings, context)
    trained = train_module(module, context, settings.training)
    module.export_policy(context.output_dir / "policy.pt")  # for the end-to-end evaluation
    acting = module.acting.agent if module.acting.agent is not None else module.acting.rule
    episodes = evaluate(
        acting,
        settings.env,
        context,
        episodes=settings.eval_episodes,
        workers=settings.eval_workers,
    )
    device = context.shared["device"]
    ground_truth = None
    if settings.eval_ground_truth and settings.env.perception.mode != "ground_truth":
        # the same routes, seeds and network with the true surroundings: the difference to
        # `test` is what perception errors cost this agent (the paper's robustness claim)
        truth_env = replace(
            settings.env, perception=replace(settings.env.perception, mode="ground_truth")
        )
        ground_truth = _drive_again(acting, truth_env, settings, context)
    shielded = None
    if settings.eval_shielded:
        # the same routes, seeds, network and perception, every action through the shield
        range_m = context.shared["world"].sensor.range_m
        under_shield = Shielded(acting, settings.shield, range_m, settings.env.accel_scale_mps2)
        shielded = _drive_again(under_shield, settings.env, settings, context)
    result = {
        "emulated": True,
        "agent": settings.agent.name,
        "backend": settings.env.backend,
        "perception": settings.env.perception.mode,
        "training": trained,
        "test": aggregate(episodes, device),
        "test_ground_truth": ground_truth,
        "test_shielded": shielded,
        "collided_routes": [e["route"] for e in episodes if e["collided"]],
        "episodes": without_scored_boxes(episodes),
    }
    _plot(context.output_dir, result)
    return result
