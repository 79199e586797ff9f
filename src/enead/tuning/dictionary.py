"""Reading the configuration dictionary a tuning sweep wrote (``<sweep dir>/dictionary.yaml``).

The sweeper writes one entry per tuning instance: its overrides (EneAD: ``tune.level=N``) and
its dictionary ``{threshold: params}`` (params keyed by the swept override names, for EneAD
``tune.model``, ``tune.skip``, ``tune.interpolation``). Downstream stages (decision,
end-to-end) need it the other way round: level -> the perception configuration that meets a
requirement; :func:`configurations_by_level` gives that.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from enead.utils.run import atomic_target

LEVEL_KEY = "level"


def configurations_by_level(path: str | Path, requirement: float) -> list[dict[str, Any]]:
    """Knobs {model, skip, interpolation} of level 1, 2, ..., k at ``requirement``.

    Raises ValueError naming the file and what is missing when the file has no instance per
    level 1..k or no entry for the requirement.
    """
    import yaml

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"no configuration dictionary at {path}: a tuning sweep writes one "
            "(`python -m enead.train -m +experiment=tune`, <sweep dir>/dictionary.yaml)"
        )
    try:
        with path.open() as stream:  # so that a YAML error's position names the file
            data = yaml.safe_load(stream)
        instances = data["instances"]
    except (yaml.YAMLError, KeyError, TypeError) as error:
        raise ValueError(f"{path}: not a tuning dictionary (instances: [...]): {error}") from None
    by_level: dict[int, dict[str, Any]] = {}
    for number, instance in enumerate(instances):
        try:
            level = _level(path, number, instance)
            params = _answer(path, level, instance, requirement)
            by_level[level] = {k.rsplit(".", 1)[-1]: v for k, v in params.items()}
        except (AttributeError, TypeError, KeyError) as error:  # a truncated or edited file
            raise ValueError(
                f"{path}: instance {number} is incomplete ({type(error).__name__}: {error}); "
                "expected overrides: [tune.level=N] and dictionary: {requirement: params}"
            ) from None
    levels = sorted(by_level)
    if levels != list(range(1, len(levels) + 1)):
        raise ValueError(f"{path}: levels {levels}; expected 1..k without gaps")
    return [by_level[level] for level in levels]


def _level(path: Path, number: int, instance: dict[str, Any]) -> int:
    overrides = dict(o.split("=", 1) for o in instance.get("overrides") or [] if "=" in o)
    level = [v for k, v in overrides.items() if k.rsplit(".", 1)[-1] == LEVEL_KEY]
    if not level:
        raise ValueError(
            f"{path}: instance {number} has no level override "
            f"(overrides {instance.get('overrides')}; expected for example tune.level=1)"
        )
    return int(level[0])


def _answer(path: Path, level: int, instance: dict[str, Any], requirement: float) -> dict:
    answers = {float(t): params for t, params in instance["dictionary"].items()}
    match = [t for t in answers if abs(t - requirement) < 1e-9]
    if not match:
        raise ValueError(
            f"{path}: level {level} has no configuration for requirement {requirement}; "
            f"it has {sorted(answers)}"
        )
    return answers[match[0]]


def tuned_answers(results: str | Path, requirement: float) -> dict[int, dict[str, Any]]:
    """{level: {"configuration": knobs, "accuracy": value}}: each level's answer at
    ``requirement`` in a finished sweep's optimization results (``.yaml`` or ``.json``), with
    the accuracy (the last objective) the sweep measured for it on the level's scenarios."""
    path = Path(results)
    data = _results(path)
    accuracy = list(data["objectives"])[-1]
    answers = {}
    for number, instance in enumerate(data["instances"]):
        level = _level(path, number, instance)
        params = _answer(path, level, instance, requirement)
        measured = [
            h["values"][accuracy]
            for h in instance["history"]
            if h.get("status") == "ok" and h["params"] == params
        ]
        answers[level] = {
            "configuration": {k.rsplit(".", 1)[-1]: v for k, v in params.items()},
            "accuracy": measured[0] if measured else None,
        }
    return dict(sorted(answers.items()))


def requirements_met(results: str | Path) -> dict[int, dict[str, Any]]:
    """{level: {"met": [thresholds], "best": value}}: per level, the accuracy requirements of
    the dictionary that some configuration the sweep evaluated meets on the level's
    scenarios (the others answer with the fallback), and the best accuracy it measured."""
    path = Path(results)
    data = _results(path)
    accuracy = list(data["objectives"])[-1]
    met = {}
    for number, instance in enumerate(data["instances"]):
        values = [h["values"][accuracy] for h in instance["history"] if h.get("status") == "ok"]
        best = max(values) if values else None
        thresholds = sorted(float(t) for t in instance["dictionary"])
        met[_level(path, number, instance)] = {
            "met": [t for t in thresholds if best is not None and best >= t],
            "of": len(thresholds),
            "best": best,
        }
    return dict(sorted(met.items()))


def _results(path: Path) -> dict[str, Any]:
    """A finished sweep's optimization results, checked for what re-reading them needs."""
    import json

    import yaml

    if not path.is_file():
        raise FileNotFoundError(
            f"no tuning results at {path} (<sweep dir>/optimization_results.yaml)"
        )
    data = (
        json.loads(path.read_text()) if path.suffix == ".json" else yaml.safe_load(path.read_text())
    )
    if not isinstance(data, dict) or "instances" not in data:
        raise ValueError(f"{path}: not a sweep's optimization results (instances: [...])")
    if "objectives" not in data:
        raise ValueError(
            f"{path}: written before the results named their objectives; rerun the sweep "
            "(its journal resumes: nothing is evaluated again)"
        )
    return data


def check_exhaustive(path: str | Path) -> None:
    """Raise ValueError unless the sweep that wrote the dictionary at ``path`` evaluated every
    configuration of its knob space on every instance (then its dictionary rule ran over the
    whole space: the exhaustive-search dictionary). Reads the sweep's metrics.json beside it."""
    import json

    path = Path(path)
    summary_path = path.parent / "metrics.json"
    if not summary_path.is_file():
        raise FileNotFoundError(
            f"{summary_path} is missing: the tuning sweep that wrote {path} writes it, with "
            "the evaluations per instance the exhaustiveness check needs"
        )
    summary = json.loads(summary_path.read_text())
    for instance in summary.get("instances", []):
        size, done = instance.get("space_size"), instance.get("evaluations")
        if size is None or done is None or done < size:
            raise ValueError(
                f"{path}: instance {instance.get('overrides')} evaluated {done} of "
                f"{size if size is not None else 'an unknown number of'} configurations, so "
                "its dictionary is not the exhaustive one; tune with "
                "hydra.sweeper.method=exhaustive or max_evals >= the space size"
            )


def rederive(results: str | Path, fallback: str) -> dict[str, Any]:
    """The dictionary of a finished sweep under another fallback rule, from the evaluations
    in its ``optimization_results.yaml`` (or ``.json``): no configuration is run again. The
    thresholds are those the sweep answered; ties go to the earlier job."""
    from enead.tuning.engine import answer_margins, dictionary_answers

    path = Path(results)
    data = _results(path)
    instances = []
    for instance in data["instances"]:
        done = [h for h in instance["history"] if h["status"] == "ok"]
        params = {h["job"]: h["params"] for h in done}
        answers = dictionary_answers(
            [(h["job"], h["values"]) for h in done],
            data["objectives"],
            [float(t) for t in instance["dictionary"]],
            highest=None,
            fallback=fallback,
        )
        highest = instance["anchors"][1]
        anchor_job = next((h["job"] for h in done if h["params"] == highest), None)
        margins = answer_margins(
            [(h["job"], h["values"]) for h in done],
            data["objectives"],
            {t: anchor_job if job is None else job for t, job in answers.items()},
        )
        quality = list(data["objectives"])[1]
        sems = {h["job"]: h["sems"][quality] for h in done if quality in h.get("sems", {})}
        instances.append(
            {
                "overrides": instance["overrides"],
                "dictionary": {
                    str(t): (params[job] if job is not None else highest)
                    for t, job in answers.items()
                },
                "margins": {str(t): m for t, m in margins.items()},
                # the standard error the task reported for each answer (None: not reported)
                "sems": {
                    str(t): sems.get(anchor_job if job is None else job)
                    for t, job in answers.items()
                },
            }
        )
    return {"fallback": fallback, "instances": instances}


def main(argv: list[str] | None = None) -> int:
    import argparse

    import yaml

    from enead.tuning.engine import FALLBACKS

    parser = argparse.ArgumentParser(
        prog="python -m enead.tuning.dictionary",
        description="Re-derive a tuning sweep's configuration dictionary under another rule "
        "for the requirements no configuration meets (no evaluation is rerun).",
    )
    parser.add_argument("results", help="<sweep dir>/optimization_results.yaml")
    parser.add_argument("--fallback", choices=FALLBACKS, required=True)
    parser.add_argument("--out", required=True, help="the dictionary.yaml to write")
    args = parser.parse_args(argv)
    try:
        dictionary = rederive(args.results, args.fallback)
    except (FileNotFoundError, ValueError) as error:
        parser.exit(2, f"error: {error}\n")
    out = Path(args.out)
    with atomic_target(out) as tmp, tmp.open("w") as stream:  # written whole or not at all
        yaml.safe_dump(dictionary, stream, sort_keys=False)
    print(f"{out}: {len(dictionary['instances'])} instances, fallback {args.fallback}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
