"""Experiment ``calibrate``: every emulator beside the figures it is calibrated to.

``python -m enead.train +experiment=calibrate`` rebuilds the calibration set (the clips the
emulators were fitted on: EneAD's stand-in for nuScenes val, a fixed benchmark set as val is)
and emulates it with other random streams than the fit, then reports for every model of the
zoo: vehicle NDS, mAP and TP errors on the val mix, emulated beside published, with the
tolerance each must meet; the
NDS ratio under every condition and severity beside the robustness figure; BEVFusion's real
nuScenes night/day and rain/sunny mAP ratios beside the emulated ones; and how widely
per-scenario NDS spreads over the scenario suite. A second set of other clips
(``generalization_scenarios``) shows how much a different scene mix moves the figures; it is
reported, not held to the tolerances: real detectors, too, score differently on other scenes.
All numbers are emulated.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from enead.config.schemas import spec
from enead.perception.calibration import Evaluator, check
from enead.perception.zoo import PerceptionConfig
from enead.utils.run import RunContext
from enead.world.dataset import build_dataset
from enead.world.scenario import ScenarioSetSettings

log = logging.getLogger(__name__)

CONFIG_KEY = "calibrate"
TOLERANCE = {
    "nds": 0.01,
    "map": 0.02,
    "mate": 0.03,
    "mase": 0.03,
    "maoe": 0.03,
    "mave": 0.03,
    "maae": 0.03,
}
RATIO_TOLERANCE_NDS = 0.03
# BEVFusion paper (arXiv 2205.13542) Tab. IV, real nuScenes val splits, mAP
REAL_SPLITS = {"night_over_day_map": 42.8 / 68.5, "rainy_over_sunny_map": 69.9 / 68.2}


@dataclass
class Settings:
    scenarios: int = spec(32, help="calibration clips (20 s each): as fitted", min=1)
    generalization_scenarios: int = spec(24, help="clips of a second, other set (0: none)", min=0)
    seed_offset: int = spec(7919, help="the second set's seed is the run's seed plus this", min=0)
    models: list[str] = spec([], help="models to check (empty: every model with an emulator)")
    workers: int = spec(2, help="worker processes for the clips", min=0)
    spread_model: str = spec("sparsebev", help="model whose per-scenario NDS spread is shown")
    plot: bool = spec(True, help="write calibration.png")


def run(context: RunContext, settings: Settings) -> dict[str, Any]:
    """Every emulator against its published figures on the calibration scenarios."""
    from enead.perception.fit import CALIBRATION_SEED

    zoo: PerceptionConfig = context.shared["perception"]
    dataset = _scenarios(context, settings, settings.scenarios, CALIBRATION_SEED)
    clips = [record.load() for record in dataset]
    evaluator = Evaluator(clips, seed=CALIBRATION_SEED)
    names = settings.models or [n for n, m in zoo.models.items() if not m.branches]
    models = _checked_models(names, evaluator, zoo)
    metrics: dict[str, Any] = {
        "check_frames": sum(c.frames for c in clips),
        "tolerance": {**TOLERANCE, "condition_nds": RATIO_TOLERANCE_NDS},
        "models": models,
        "all_within_tolerance": all(
            all(m["within_tolerance"].values()) and m["conditions_within_tolerance"]
            for m in models.values()
        ),
    }
    if "bevfusion" in zoo.models:
        metrics["bevfusion_real_splits"] = _real_splits(evaluator, zoo)
    metrics["per_scenario_nds"] = _spread(evaluator, dataset, zoo, settings.spread_model)
    if settings.generalization_scenarios:
        metrics["generalization"] = _generalization(context, settings, names, models, zoo)
    if settings.plot:
        _plot(context.output_dir / "calibration.png", models)
    return metrics


def _scenarios(context: RunContext, settings: Settings, count: int, seed: int):
    dataset, _ = build_dataset(
        context.shared["world"],
        ScenarioSetSettings(count=count),
        seed,
        context.shared["energy"],
        context.cfg.paths.cache_dir,
        workers=settings.workers,
    )
    return dataset


def _checked_models(names: list[str], evaluator: Evaluator, zoo: PerceptionConfig):
    """Each model's check, with whether its clean figures and its per-condition NDS are
    within the tolerances."""
    from tqdm import tqdm

    models: dict[str, Any] = {}
    for name in tqdm(names, desc="checking emulators", unit="model"):
        model = zoo.model(name)
        result = check(model, evaluator, zoo)
        clean = result["clean"]
        within = {
            k: abs(clean["emulated"][k] - v) <= TOLERANCE[k]
            for k, v in clean["published"].items()
            if v is not None
        }
        ratio_ok = all(
            abs(row["emulated_nds"] - row["published_nds"]) <= RATIO_TOLERANCE_NDS
            for rows in result["conditions"].values()
            for row in rows
        )
        models[name] = {
            "label": model.label,
            "emulated": True,
            **result,
            "within_tolerance": within,
            "conditions_within_tolerance": ratio_ok,
        }
    return models


def _real_splits(evaluator: Evaluator, zoo: PerceptionConfig) -> dict[str, Any]:
    """BEVFusion's night/day and rain/day mAP ratios against the published real splits."""
    model = zoo.model("bevfusion").emulator
    severity = zoo.val_mix_severity
    day = evaluator.metrics(model, evaluator.uniform("clear", 0), "real").mean_ap
    night = evaluator.metrics(model, evaluator.uniform("night", severity), "real").mean_ap
    rain = evaluator.metrics(model, evaluator.uniform("rain", severity), "real").mean_ap
    return {
        "published": REAL_SPLITS,
        "emulated": {"night_over_day_map": night / day, "rainy_over_sunny_map": rain / day},
        "note": "night is calibrated to MultiCorrupt's dark corruption; real nuScenes night "
        "scenes also differ in traffic and scene content, which a light-only "
        "condition does not model",
    }


def _generalization(context, settings: Settings, names, models, zoo) -> dict[str, Any]:
    """The same models on scenarios the calibration never saw (another seed)."""
    seed = context.seed + settings.seed_offset
    other = _scenarios(context, settings, settings.generalization_scenarios, seed)
    elsewhere = Evaluator([r.load() for r in other], seed=seed)
    return {
        name: {
            "published": models[name]["clean"]["published"],
            "emulated": elsewhere.metrics(
                zoo.model(name).emulator, elsewhere.mix(zoo), "other"
            ).summary(),
        }
        for name in names
    }


def _spread(evaluator: Evaluator, dataset, zoo: PerceptionConfig, name: str) -> dict[str, Any]:
    """NDS of each clip under its own condition: how widely difficulty spreads."""
    params = zoo.model(name).emulator
    values = []
    for index, record in enumerate(dataset):
        if len(evaluator.clips[index].gt) == 0:
            continue  # no vehicle within 50 m: NDS undefined
        s = record.spec
        nds = (
            evaluator.only(index).metrics(params, [(s.condition, s.severity)], f"spread{index}").nds
        )
        values.append((nds, s.condition, s.severity, s.density_band))
    scores = np.array([v[0] for v in values])
    return {
        "model": name,
        "scenarios": len(values),
        "min": float(scores.min()),
        "p10": float(np.percentile(scores, 10)),
        "median": float(np.median(scores)),
        "p90": float(np.percentile(scores, 90)),
        "max": float(scores.max()),
        "by_condition": {
            c: float(np.mean([v[0] for v in values if v[1] == c]))
            for c in sorted({v[1] for v in values})
        },
    }


def _plot(path, models: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(models)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    x = np.arange(len(names))
    for offset, key, label in ((-0.2, "published", "published"), (0.2, "emulated", "emulated")):
        axes[0].bar(x + offset, [models[n]["clean"][key]["nds"] for n in names], 0.4, label=label)
    axes[0].set_xticks(x, names, rotation=30, ha="right")
    axes[0].set_ylabel("vehicle NDS (val mix)")
    axes[0].set_title("clean: emulated beside published")
    axes[0].legend()
    for name in names:
        for rows in models[name]["conditions"].values():
            axes[1].scatter(
                [r["published_nds"] for r in rows], [r["emulated_nds"] for r in rows], s=12
            )
    axes[1].plot([0, 0.8], [0, 0.8], color="gray", lw=0.8)
    axes[1].set_xlabel("published NDS under a condition")
    axes[1].set_ylabel("emulated NDS")
    axes[1].set_title("robustness, every model, condition and severity")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
