"""Accuracy requirements that drive the same configurations are driven once.

An end-to-end run reads its accuracy requirement for one thing: each level's configuration,
looked up in the tuning dictionary (enead.tuning.dictionary.configurations_by_level). Two
requirements whose lookups agree at every level drive the same configurations on the same
routes, with the same seeds, policy and classifier, so their drives are one and the same
(tests/test_pipeline.py drives both and compares). The requirements stage of `make
reproduce` therefore drives each distinct configuration map once, at its first requirement
in A1..A8 order; every later requirement of that map gets the driven one's metrics with its
own requirement and ``drives_of`` naming the requirement whose drives they are.
"""

from __future__ import annotations

import json
from pathlib import Path

from enead.tuning.dictionary import configurations_by_level
from enead.utils.run import write_json_atomic

DRIVES_OF = "drives_of"  # the metrics key naming the requirement whose drives these are


def requirement_thresholds(overrides: list[str] | tuple[str, ...] = ()) -> dict[str, float]:
    """{A1: NDS, ...} of the accuracy config composed with ``overrides``."""
    from enead.config import compose_groups

    accuracy = compose_groups("accuracy", overrides=list(overrides))[1]["accuracy"]
    return {name: float(value) for name, value in accuracy.thresholds.items()}


def shared_requirements(dictionary: str | Path, thresholds: dict[str, float]) -> dict[str, str]:
    """{requirement: the earlier requirement whose drives it shares} for every requirement
    whose configuration at each level equals an earlier one's (in ``thresholds``' order);
    the requirements missing from it are the ones to drive."""
    first_of_map: dict[str, str] = {}
    shared = {}
    for name, threshold in thresholds.items():
        key = json.dumps(configurations_by_level(dictionary, threshold), sort_keys=True)
        driven = first_of_map.setdefault(key, name)
        if driven != name:
            shared[name] = driven
    return shared


def write_shared(folder: Path, shared: dict[str, str], thresholds: dict[str, float]) -> None:
    """``<folder>/<requirement>/metrics.json`` for each shared requirement: the driven
    requirement's metrics, relabelled with its own requirement and ``drives_of``."""
    for name, driven in shared.items():
        source = folder / driven / "metrics.json"
        if not source.is_file():
            raise FileNotFoundError(f"{source} is missing: requirement {driven} did not finish")
        metrics = json.loads(source.read_text())
        if metrics["perception"]["requirement"] != thresholds[driven]:
            raise ValueError(
                f"{source} was driven at requirement {metrics['perception']['requirement']}, "
                f"not {driven}'s {thresholds[driven]}"
            )
        metrics["perception"]["requirement"] = thresholds[name]
        metrics[DRIVES_OF] = driven
        write_json_atomic(folder / name / "metrics.json", metrics)
