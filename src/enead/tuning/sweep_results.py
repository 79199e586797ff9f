"""What a finished tuning instance leaves in the sweep dir (``hydra/sweeper=enead_bo``).

``optimization_results.yaml`` / ``.json``: per instance every evaluation, the Pareto front,
the dictionary (requirement -> configuration), each answer's margin over its requirement and,
where the task reports it, the standard error of the answer's quality; ``dictionary.yaml``:
the dictionaries alone; ``metrics.json``: a summary in the shape of a run's metrics.

A task reports an objective's standard error (for example over emulator draws averaged) as
``<objective>_sem`` beside the objective in its returned dict; the sweeper records it with the
evaluation and with every answer that evaluation gives.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from enead.tuning.engine import Instance, answer_margins


def evaluation_sems(value: dict[str, Any], objectives: dict[str, str]) -> dict[str, float]:
    """The ``<objective>_sem`` figures a task returned beside its objectives."""
    return {
        name: float(value[f"{name}_sem"])
        for name in objectives
        if value.get(f"{name}_sem") is not None
    }


def instance_result(
    settings: Any,
    number: int,
    overrides: list[str],
    tuner: Instance,
    history: list[dict[str, Any]],
    configurations: list[dict[str, Any]],
) -> dict[str, Any]:
    """One instance's record: its evaluations, front, dictionary, margins and answers' SEMs."""
    s = settings
    dictionary = tuner.dictionary(s.thresholds, s.fallback) if tuner.history else {}
    quality = list(s.objectives)[1]
    sem_of = {e["index"]: e["sems"][quality] for e in history if quality in e.get("sems", {})}
    return {
        "instance": number,
        "overrides": list(overrides),
        "space_size": len(configurations),
        "anchors": [configurations[a] for a in s.anchors],
        "history": [
            {
                "job": e["job"],
                "status": e["status"],
                "params": configurations[e["index"]],
                **({"values": e["values"]} if e["status"] == "ok" else {"error": e["error"]}),
                **({"sems": e["sems"]} if e.get("sems") else {}),
            }
            for e in history
        ],
        "pareto": [{"params": configurations[o.index], "values": o.values} for o in tuner.pareto()],
        "dictionary": {str(t): configurations[i] for t, i in dictionary.items()},
        # how far each answer's measured quality clears its requirement (< 0: a fallback)
        "margins": {
            str(t): m
            for t, m in answer_margins(
                [(o.index, o.values) for o in tuner.history], s.objectives, dictionary
            ).items()
        },
        # the standard error of each answer's measured quality (None: not reported)
        "sems": {str(t): sem_of.get(i) for t, i in dictionary.items()},
    }


def write_results(
    sweep_dir: Path, settings: Any, config: Any, results: list[dict[str, Any]]
) -> None:
    """optimization_results.{yaml,json}, dictionary.yaml and metrics.json, each atomically."""
    from omegaconf import OmegaConf

    from enead.utils.run import write_json_atomic

    def plain(x):
        return json.loads(
            json.dumps(x, default=lambda v: v.item() if hasattr(v, "item") else str(v))
        )

    payload = plain(
        {
            "method": settings.method,
            "meta": settings.meta,
            "meta_weighting": settings.meta_weighting,
            "meta_uncertainty": settings.meta_uncertainty,
            "acquisition": settings.acquisition,
            "known_cost": settings.known_cost,
            "fallback": settings.fallback,
            "objectives": dict(settings.objectives),
            "instances": results,
        }
    )
    dictionaries = {
        "instances": [
            {"overrides": r["overrides"], "dictionary": r["dictionary"]}
            for r in payload["instances"]
        ]
    }
    for name, data in (
        ("optimization_results.yaml", payload),
        ("dictionary.yaml", dictionaries),
    ):
        _save_yaml_atomic(OmegaConf.create(data), sweep_dir / name)
    write_json_atomic(sweep_dir / "optimization_results.json", payload)
    write_json_atomic(sweep_dir / "metrics.json", _summary(settings, config, payload))


def _save_yaml_atomic(node: Any, path: Path) -> None:
    from omegaconf import OmegaConf

    from enead.utils.run import atomic_target

    with atomic_target(path) as tmp:
        OmegaConf.save(node, tmp)


def _summary(settings: Any, config: Any, payload: dict[str, Any]) -> dict[str, Any]:
    """The sweep in the shape of a run's metrics.json (EneAD's reproduce reads it)."""
    return {
        "experiment": config.get("task_name", "sweep"),
        "seed": settings.seed,
        "smoke": bool(config.get("smoke", False)),
        "method": settings.method,
        "instances": [
            {
                "overrides": r["overrides"],
                "evaluations": sum(h["status"] == "ok" for h in r["history"]),
                "space_size": r["space_size"],
                "failed": sum(h["status"] != "ok" for h in r["history"]),
                "dictionary": r["dictionary"],
            }
            for r in payload["instances"]
        ],
    }
