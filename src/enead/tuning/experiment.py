"""Experiment ``tune``: one configuration evaluated on one difficulty level's scenarios.

``python -m enead.train -m +experiment=tune`` runs the enead_bo sweeper over the paper's knob
space (model x frames skipped x interpolation), one tuning instance per level, and writes the
configuration dictionary (levels x accuracy requirements A1..A8) into the sweep dir. A single
run (without ``-m``) evaluates the configuration given by ``tune.model``, ``tune.skip`` and
``tune.interpolation`` on level ``tune.level``. Levels come from the one levels artefact
(config group ``levels``, enead.perception.levels): a scenario is on its kind's level; tuning
uses the training scenarios. Every figure is emulated.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from enead.config import ConfigError
from enead.config.schemas import spec
from enead.utils.run import RunContext
from enead.world.scenario import ScenarioSetSettings

log = logging.getLogger(__name__)

CONFIG_KEY = "tune"


@dataclass
class Settings:
    dataset: ScenarioSetSettings = spec(ScenarioSetSettings(), help="the scenario dataset")
    split: str = spec("train", help="scenarios tuned on", choices=["train", "test"])
    level: int = spec(1, help="the difficulty level evaluated (1 = easiest)", min=1)
    model: str = spec("bevfusion_e", help="knob: perception model (a zoo name)")
    skip: int = spec(0, help="knob: frames skipped before the next run", min=0)
    interpolation: str = spec("linear", help="knob: how skipped frames are filled")
    workers: int = spec(2, help="processes generating missing clips", min=0)
    draws: int = spec(
        1,
        help="emulator draws averaged per evaluation (> 1: the NDS's standard error too); "
        "with target_sem, the pilot draws",
        min=1,
    )
    target_sem: float | None = spec(
        None,
        help="NDS standard error aimed at: the pilot's std sets the draws (Stein's two-stage "
        "rule); null = exactly `draws`",
        exclusive_min=0.0,
        max=1.0,
    )
    max_draws: int = spec(32, help="most draws one evaluation takes with target_sem", min=1)
    threads: int = spec(
        1,
        help="torch threads for the trajectory predictor (its batches are small: with two "
        "jobs side by side, 2 threads each took 2.0-2.3x the time of 1: "
        "tests/benchmarks/predictor_threads.py)",
        min=1,
    )


def estimated_flops_per_s(params: dict[str, Any], config: Any) -> float:
    """The knob space's cost before running anything: the model's FLOPs per run at the sensor
    rate, divided by the frames skipped (the sweeper's ``cost_estimate``)."""
    from enead.config import validate_node
    from enead.config.schemas import shared_schema

    zoo = validate_node(config.perception, shared_schema("perception"), "perception")
    model = zoo.model(str(params["tune.model"]))
    rate_hz = 1.0 / float(config.world.step_s)
    return model.cost.gflops_per_run * 1e9 * rate_hz / (int(params["tune.skip"]) + 1)


def exact_flops_per_s(params: dict[str, Any], config: Any) -> float:
    """A configuration's FLOPs per second as the evaluator counts them, before running it (the
    sweeper's ``known_cost``): the model's FP32-equivalent FLOPs per run times its key frames
    in a clip of ``tune.dataset.duration_s`` (ceil(frames / (skip + 1)): the first frame is
    a key frame), over the clip's seconds. Exact for a model without condition branches, but
    for the trajectory predictor's own FLOPs ('prediction'), which depend on the tracks:
    4e-8 of the total in the 2026-12-21 tuning table."""
    from enead.config import validate_node
    from enead.config.schemas import shared_schema
    from enead.energy.perception import fp32_equivalent_flops

    zoo = validate_node(config.perception, shared_schema("perception"), "perception")
    device = validate_node(config.device, shared_schema("device"), "device")
    model = zoo.model(str(params["tune.model"]))
    if model.branches:
        raise ConfigError(
            f"tune.model = {model.name!r} runs a branch per condition, so its cost depends on "
            "the scenes: give hydra.sweeper.known_cost only for models without branches"
        )
    step_s = float(config.world.step_s)
    frames = int(round(float(config.tune.dataset.duration_s) / step_s))
    runs = -(-frames // (int(params["tune.skip"]) + 1))
    flops = fp32_equivalent_flops(
        model.cost.gflops_per_run * 1e9 * runs, model.cost.precision, device
    )
    return flops / (frames * step_s)


def check_knobs(settings: Settings, space, zoo) -> None:
    """The configuration's knob values against the knob space (conf/knobs) and the zoo,
    before any work: a ConfigError naming the key and what is allowed."""
    for knob in ("model", "skip", "interpolation"):
        value = getattr(settings, knob)
        allowed = (space.knobs if space is not None else {}).get(knob)
        if allowed is not None and value not in allowed:
            raise ConfigError(
                f"tune.{knob} = {value!r} is not in the knob space {space.name!r} "
                f"(conf/knobs/{space.name}.yaml): allowed {list(allowed)}"
            )
    if settings.model not in zoo.models:
        raise ConfigError(f"tune.model = {settings.model!r}: not a zoo model ({list(zoo.models)})")


def check_draws(settings: Settings) -> None:
    """The two-stage rule's settings agree, before any work (a ConfigError naming them)."""
    if settings.target_sem is not None and (
        settings.draws < 2 or settings.max_draws < settings.draws
    ):
        raise ConfigError(
            f"tune.target_sem = {settings.target_sem} needs tune.draws >= 2 (the pilot that "
            f"measures the std) and tune.max_draws >= tune.draws; got tune.draws = "
            f"{settings.draws}, tune.max_draws = {settings.max_draws}"
        )


def run(context: RunContext, settings: Settings) -> dict[str, Any]:
    import torch

    from enead.perception.configuration import Configuration, ConfigurationEvaluator
    from enead.world.dataset import build_dataset

    torch.set_num_threads(settings.threads)
    check_knobs(settings, context.shared.get("knobs"), context.shared["perception"])
    check_draws(settings)
    levels_count = context.shared["levels"].count
    if settings.level > levels_count:
        raise ConfigError(f"tune.level = {settings.level}: levels are 1..{levels_count}")
    world, zoo = context.shared["world"], context.shared["perception"]
    cache_dir = context.cfg.paths.cache_dir
    dataset, _ = build_dataset(
        world,
        settings.dataset,
        context.seed,
        context.shared["energy"],
        cache_dir,
        workers=settings.workers,
    )
    levels = run_levels(context, list(dataset))
    chosen = level_scenarios(list(dataset), levels, settings.level, settings.split)
    knobs = context.shared["knobs"].knobs
    configuration = Configuration.from_knobs(
        {"model": settings.model, "skip": settings.skip, "interpolation": settings.interpolation},
        zoo,
        knobs.get("skip"),
    )
    evaluator = ConfigurationEvaluator(
        zoo,
        context.shared["device"],
        chosen,
        cache_dir,
        context.seed,
        world.step_s,
        settings.draws,
        settings.target_sem,
        settings.max_draws,
    )
    result = evaluator.evaluate(configuration)
    log.info(
        "level %d, %s: vehicle NDS %.3f, %.1f GFLOPs/s (emulated)",
        settings.level,
        configuration,
        result.vehicle_nds,
        result.flops_per_s / 1e9,
    )
    return {
        "emulated": True,
        "level": settings.level,
        "scenarios": len(chosen),
        "levels": levels.summary(),
        **result.summary(),
    }


def run_levels(context: RunContext, records):
    """The run's levels artefact (``levels.file``, or cut from ``records``, cached)."""
    from enead.perception.levels import levels_for

    return levels_for(
        records,
        context.shared["perception"],
        context.shared["levels"],
        context.seed,
        context.shared["world"].step_s,
        context.cfg.paths.cache_dir,
        "+experiment=tune",
    )


def level_scenarios(records, levels, level: int, split: str) -> list:
    """The ``split`` scenarios on difficulty level ``level`` (a tuning instance's scenarios)."""
    chosen = [r for r in records if r.spec.split == split and levels.level_of(r.spec) == level]
    if not chosen:
        raise ValueError(
            f"level {level} has no {split} scenarios in this dataset of {len(records)} "
            f"(levels from {levels.path})"
        )
    return chosen


@dataclass
class TuningInputs:
    """What ``+experiment=tune`` evaluates on, outside Hydra (the study and the analyses):
    its composed config and shared groups, the validated settings, the scenario dataset and
    the levels cut from it."""

    cfg: Any
    groups: dict[str, Any]
    settings: Settings
    cache_dir: Path
    records: list
    levels: Any

    @classmethod
    def compose(cls, overrides: list[str], workers: int, purpose: str) -> TuningInputs:
        """``+experiment=tune`` with ``overrides``: the dataset built or reused (``workers``
        processes) and its levels (``purpose`` names the caller in the levels' messages)."""
        from enead.config import compose_groups
        from enead.config.validate import validate_node
        from enead.perception.levels import levels_for
        from enead.world.dataset import build_dataset

        cfg, groups = compose_groups(
            "world",
            "energy",
            "perception",
            "device",
            "knobs",
            "accuracy",
            "levels",
            overrides=["+experiment=tune", *overrides],
        )
        settings = validate_node(cfg.tune, Settings, "tune")
        cache_dir = Path(cfg.paths.cache_dir)
        world = groups["world"]
        dataset, _ = build_dataset(
            world, settings.dataset, cfg.seed, groups["energy"], cache_dir, workers=workers
        )
        records = list(dataset)
        levels = levels_for(
            records,
            groups["perception"],
            groups["levels"],
            cfg.seed,
            world.step_s,
            cache_dir,
            purpose,
        )
        return cls(cfg, groups, settings, cache_dir, records, levels)

    def evaluator(self, level: int, seed: int | None = None):
        """A ConfigurationEvaluator on ``level``'s scenarios of the tuned split, drawing as
        the settings say (``seed``: the detector draws' seed, default the run's)."""
        from enead.perception.configuration import ConfigurationEvaluator

        s = self.settings
        return ConfigurationEvaluator(
            self.groups["perception"],
            self.groups["device"],
            level_scenarios(self.records, self.levels, level, s.split),
            self.cache_dir,
            self.cfg.seed if seed is None else seed,
            self.groups["world"].step_s,
            s.draws,
            s.target_sem,
            s.max_draws,
        )
