"""Experiment ``end_to_end``: one compared framework driven over the test routes.

``python -m enead.train +experiment=end_to_end framework=auto|sparse|quantize|distill|
ecofusion|enead|oracle`` drives every test route of the decision experiment's route set
(``repeats`` times, with different perception noise) with the framework's perception and the
trained policy it names, and writes metrics.json: the driving and energy metrics overall and
per density band (enead.decision.metrics: Ene-P, Ene-Q, Ene-D, DR, TTC-R, VEL, AC, DEC,
collisions, configuration switches per km), the classifier's in-loop accuracy against the
routes' true levels, and every episode. A framework (config group ``framework``) is a policy
plus perception settings over ``end_to_end.env.perception``:

- a fixed configuration (Auto, Sparse, Quantize, Distill, EcoFusion: ``assignment: draw``
  with one configuration);
- EneAD: ``assignment: predicted``, the classifier in the loop
  (enead.pipeline.level_source) picking from the tuning dictionary;
- Oracle: ``assignment: level``, the routes' true levels, with a dictionary that must come
  from a search of the whole knob space (``exhaustive: true`` checks it).

Any framework can drive under the safety shield (beyond the paper, whose frameworks are
unshielded): ``end_to_end.framework.shield=[lane_change]`` (the check measured alone in
docs/decision.md) or ``[longitudinal,lane_change]`` (enead.decision.agents.shield).

``python -m enead.sweep end_to_end`` runs every framework (one job each, joblib, 2 workers);
``enead.report.end_to_end`` compares them.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass
from typing import Any

from omegaconf import OmegaConf

from enead.config import ConfigError
from enead.config.schemas import spec
from enead.decision.agents import AGENTS
from enead.decision.agents.shield import check_names
from enead.decision.env import EnvSettings
from enead.decision.metrics import aggregate, pooled_nds_per_level, without_scored_boxes
from enead.pipeline.level_source import ClassifierLoopSettings, ClassifierSourceFactory
from enead.utils.run import RunContext

log = logging.getLogger(__name__)

CONFIG_KEY = "end_to_end"


@dataclass
class FrameworkSettings:
    name: str = spec("enead", help="short name (a key of summary.json's frameworks)")
    label: str = spec("", help="what the framework is, for the report")
    policy: str = spec("enead", help="the agent whose trained policy drives", choices=list(AGENTS))
    perception: dict[str, Any] = spec(
        {}, help="settings over end_to_end.env.perception (enead.decision.env.PerceptionSettings)"
    )
    exhaustive: bool = spec(
        False, help="require a dictionary from a search of the whole knob space (the Oracle)"
    )
    shield: list[str] = spec(
        [],
        help="the safety shield's checks the policy drives under: [] (unshielded, the "
        "paper's), [lane_change], [longitudinal, lane_change] (beyond the paper)",
    )

    def __post_init__(self) -> None:
        check_names(self.shield, "framework.shield")


@dataclass
class Settings:
    framework: FrameworkSettings = spec(FrameworkSettings(), help="config group framework/")
    env: EnvSettings = spec(EnvSettings(), help="the driving environment (the decision's routes)")
    policies: dict[str, str | None] = spec(
        {},
        help="agent name -> policy.pt of its decision run (make reproduce: the decision "
        "stage's); the rule driver needs none",
    )
    classifier: ClassifierLoopSettings = spec(
        ClassifierLoopSettings(), help="the difficulty classifier in the loop (EneAD)"
    )
    repeats: int = spec(3, help="drives per test route, each with its own perception noise", min=1)
    eval_episodes: int = spec(0, help="test routes driven (0 = every test route)", min=0)
    eval_workers: int = spec(1, help="processes driving the routes (1 inside a 2-job sweep)", min=1)


def framework_env(settings: Settings) -> EnvSettings:
    """The env settings with the framework's perception over them (validated)."""
    from enead.config import validate_node

    env = OmegaConf.merge(
        OmegaConf.structured(settings.env),
        {"perception": settings.framework.perception},
    )
    return validate_node(
        env, EnvSettings, f"{CONFIG_KEY}.env (framework {settings.framework.name})"
    )


def acting_policy(settings: Settings, context: RunContext):
    """The framework's greedy policy, under the shield's checks it names (if any)."""
    policy = _policy(settings, context)
    checks = settings.framework.shield
    if not checks:
        return policy
    from enead.decision.agents.shield import Shielded, ShieldSettings

    shield = ShieldSettings.with_checks(checks)
    range_m = context.shared["world"].sensor.range_m
    return Shielded(policy, shield, range_m, settings.env.accel_scale_mps2)


def _policy(settings: Settings, context: RunContext):
    """The greedy acting network the framework names."""
    name = settings.framework.policy
    if name == "rule":  # no training: the driver's default settings
        from enead.decision.agents.rule import RuleDriver, RuleSettings

        params_per_choice = 2  # (steering, velocity change): the env's action space
        return RuleDriver(
            RuleSettings(),
            context.shared["world"].sensor.range_m,
            settings.env.accel_scale_mps2,
            params_per_choice,
        )
    if not settings.policies.get(name):
        raise ConfigError(
            f"framework {settings.framework.name!r} drives with the {name!r} policy, but "
            f"end_to_end.policies.{name} is not set: pass "
            f"end_to_end.policies.{name}=<decision run>/policy.pt"
        )
    from enead.decision.module import load_policy

    return load_policy(settings.policies[name])


def in_loop_accuracy(episodes: list[dict[str, Any]]) -> dict[str, Any] | None:
    """Classifications in the loop whose level equals the route's true level (its kind's, from
    the levels artefact: enead.perception.levels), overall and per true level, with the
    configuration switches per km and the safe rate (predicted level >= true level); None
    without a classifier."""
    total = right = safe = 0
    per_level: dict[str, list[float]] = {}  # right, safe, classifications, switches, km
    for episode in episodes:
        truth = episode.get("level")
        cell = per_level.setdefault(str(truth), [0, 0, 0, 0, 0.0])
        cell[3] += episode.get("switches", 0)
        cell[4] += episode.get("distance_km", 0.0)
        for level, count in episode.get("predictions", {}).items():
            hit, above = int(level) == truth, int(level) >= (truth or 0)
            total, right, safe = total + count, right + count * hit, safe + count * above
            cell[0] += count * hit
            cell[1] += count * above
            cell[2] += count
    if not total:
        return None
    return {
        "classifications": total,
        "accuracy": right / total,
        "safe_rate": safe / total,
        "per_true_level": {k: v[0] / v[2] for k, v in sorted(per_level.items()) if v[2]},
        "safe_rate_per_true_level": {k: v[1] / v[2] for k, v in sorted(per_level.items()) if v[2]},
        "switches_per_km_per_true_level": {
            k: v[3] / v[4] for k, v in sorted(per_level.items()) if v[4] > 0
        },
    }


def run(context: RunContext, settings: Settings) -> dict[str, Any]:
    from enead.decision.experiment import evaluate

    framework = settings.framework
    env = framework_env(settings)
    perception = env.perception
    if framework.exhaustive:
        from enead.tuning.dictionary import check_exhaustive

        if not perception.dictionary:
            raise ConfigError(
                f"framework {framework.name!r} needs the exhaustive-search dictionary: set "
                "end_to_end.env.perception.dictionary to a tuning sweep's dictionary.yaml"
            )
        check_exhaustive(perception.dictionary)
    make_source = None
    if perception.dictionary:  # its errors name the file, before any driving
        from enead.tuning.dictionary import configurations_by_level

        configurations_by_level(perception.dictionary, perception.requirement)
    if perception.mode == "emulated" and perception.assignment == "predicted":
        if not settings.classifier.checkpoint:
            raise ConfigError(
                f"framework {framework.name!r} runs the classifier in the loop: set "
                "end_to_end.classifier.checkpoint=<classifier run>/checkpoints/last.ckpt"
            )
        from enead.pipeline.level_source import load_classifier

        load_classifier(settings.classifier.checkpoint)  # a bad file fails now, by name
        make_source = ClassifierSourceFactory(
            settings.classifier.checkpoint,
            settings.classifier.rate_hz,
            context.shared["world"].road.lane_width_m,
            context.seed,
            settings.classifier.vote_window,
            settings.classifier.threshold,
        )
    acting = acting_policy(settings, context)
    started = time.perf_counter()
    episodes = evaluate(
        acting,
        env,
        context,
        episodes=settings.eval_episodes,
        workers=settings.eval_workers,
        repeats=settings.repeats,
        make_level_source=make_source,
    )
    device = context.shared["device"]
    result = {
        "emulated": True,
        "framework": framework.name,
        "label": framework.label,
        "policy": framework.policy,
        "shield": list(framework.shield),
        "perception": asdict(perception),
        "classifier_rate_hz": settings.classifier.rate_hz if make_source else None,
        "classifier_threshold": settings.classifier.threshold if make_source else None,
        "repeats": settings.repeats,
        "device": device.name,
        "test": aggregate(episodes, device),
        "in_loop_classifier": in_loop_accuracy(episodes),
        "perception_nds_per_true_level": pooled_nds_per_level(episodes),
        "seconds": time.perf_counter() - started,
        "episodes": without_scored_boxes(episodes),
    }
    overall = result["test"]["overall"]
    log.info(
        "%s: Ene-P %.3f kWh/100 km, Ene-D %.2f, DR %.3f km/kWh, TTC-R %.2f%%, %d collisions "
        "in %d episodes",
        framework.name,
        overall["ene_p"],
        overall["ene_d"],
        overall["dr"],
        overall["ttc_r"],
        overall["collisions"],
        overall["episodes"],
    )
    return result
