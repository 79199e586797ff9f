"""The sweep behind ``hydra/sweeper=enead_bo``: instances one after another, a journal, results.

Every finished evaluation is appended to ``<sweep dir>/journal.jsonl`` (one JSON line, flushed
and fsync'd) before the next proposal. Rerunning the same command on the same sweep dir
replays the journal: finished evaluations are told to the engine again in their order, none is
repeated, and job numbers continue after the highest one used. With the same seed the
proposals are the same as in an uninterrupted run (the forests are seeded and the replayed
history is identical), so the results are too.
"""

from __future__ import annotations

import importlib
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from enead.tuning.baselines import PROPOSERS
from enead.tuning.engine import (
    ACQUISITIONS,
    FALLBACKS,
    META_UNCERTAINTIES,
    Instance,
    TuningError,
    meta_prior,
)
from enead.tuning.surrogate import DiscreteSpace
from enead.tuning.sweep_results import evaluation_sems, instance_result, write_results
from enead.utils.progress import Progress

log = logging.getLogger(__name__)

METHODS = ("bo", "heuristic", "rl", "random", "exhaustive")


def parse_params(params: dict[str, str]) -> DiscreteSpace:
    """Hydra sweep overrides (``choice(...)``, ``range(...)``, ``a,b``) -> the discrete space."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    if not params:
        raise TuningError("hydra.sweeper.params is empty: give the search space")
    parser = OverridesParser.create()
    knobs = {}
    for name, text in params.items():
        override = parser.parse_override(f"{name}={text}")
        if not override.is_sweep_override() or not override.is_discrete_sweep():
            raise TuningError(
                f"params.{name} = {text!r}: a discrete sweep is needed (choice(...), "
                "range(...) or a,b); continuous intervals are not supported"
            )
        knobs[name] = list(override.sweep_iterator())
    return DiscreteSpace.of(knobs)


def _override_value(value: Any) -> str:
    return str(value).lower() if isinstance(value, bool) else str(value)


@dataclass
class SweepSettings:
    space: DiscreteSpace
    objectives: dict[str, str]
    instances: list[list[str]]
    meta: bool
    meta_weighting: str
    requirements: dict[str, list[float]]
    anchors: tuple[int, int]
    method: str
    max_evals: int
    batch_size: int
    seed: int
    max_failure_rate: float
    convergence_tolerance: float
    convergence_patience: int
    fallback: str = "most_accurate"
    meta_uncertainty: str = "residual"
    acquisition: str = "ehvi"
    known_cost: str | None = None  # dotted path of the cost objective's exact function
    known_costs: Any = None  # its value per configuration (space order), or None

    @property
    def thresholds(self) -> list[float]:
        """The quality objective's accuracy requirements (what the dictionary answers)."""
        return [float(t) for t in self.requirements.get(list(self.objectives)[1], [])]

    @classmethod
    def of(cls, settings: dict[str, Any], app_config: Any = None) -> SweepSettings:
        space = parse_params(settings.get("params") or {})
        objectives = dict(settings.get("objectives") or {})
        if len(objectives) != 2:
            raise TuningError(
                f"hydra.sweeper.objectives: name exactly two, the cost first, then the quality "
                f"(got {list(objectives)})"
            )
        method = settings.get("method", "bo")
        if method not in METHODS:
            raise TuningError(f"hydra.sweeper.method = {method!r}; allowed: {list(METHODS)}")
        requirements = dict(settings.get("requirements") or {})
        for name in requirements:
            if name not in objectives:
                raise TuningError(
                    f"hydra.sweeper.requirements.{name}: not an objective ({list(objectives)})"
                )
        instances = [list(i) for i in (settings.get("instances") or [[]])]
        for key, low in (("max_evals", 2), ("batch_size", 1), ("convergence_patience", 1)):
            value = settings.get(key, low)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise TuningError(f"hydra.sweeper.{key} = {value!r}: an integer >= {low}")
        rate = float(settings.get("max_failure_rate", 0.25))
        if not 0.0 <= rate <= 1.0:
            raise TuningError(f"hydra.sweeper.max_failure_rate = {rate}: within [0, 1]")
        return cls(
            space=space,
            objectives=objectives,
            instances=instances,
            meta=bool(settings.get("meta", True)),
            meta_weighting=cls._weighting(settings.get("meta_weighting", "mean")),
            requirements=requirements,
            anchors=cls._anchors(space, settings, app_config),
            method=method,
            max_evals=int(settings.get("max_evals", 80)),
            batch_size=int(settings.get("batch_size", 1)),
            seed=int(settings.get("seed", 0)),
            max_failure_rate=rate,
            convergence_tolerance=float(settings.get("convergence_tolerance", 0.0)),
            convergence_patience=int(settings.get("convergence_patience", 5)),
            fallback=cls._fallback(settings.get("fallback", "most_accurate")),
            meta_uncertainty=cls._uncertainty(settings.get("meta_uncertainty", "residual")),
            acquisition=cls._acquisition(
                settings.get("acquisition", "ehvi"), requirements.get(list(objectives)[1])
            ),
            known_cost=settings.get("known_cost"),
            known_costs=cls._known_costs(space, settings.get("known_cost"), app_config),
        )

    @staticmethod
    def _known_costs(space: DiscreteSpace, path: Any, app_config: Any) -> Any:
        """Every configuration's cost from ``hydra.sweeper.known_cost`` (None: modelled)."""
        if path is None:
            return None
        function = _function("known_cost", path)
        costs = np.array([float(function(c, app_config)) for c in space.configurations()])
        if not np.all(np.isfinite(costs)):
            bad = space.configurations()[int(np.flatnonzero(~np.isfinite(costs))[0])]
            raise TuningError(f"hydra.sweeper.known_cost = {path!r}: not finite for {bad}")
        return costs

    @staticmethod
    def _fallback(value: Any) -> str:
        if value not in FALLBACKS:
            raise TuningError(f"hydra.sweeper.fallback = {value!r}; allowed: {list(FALLBACKS)}")
        return str(value)

    @staticmethod
    def _uncertainty(value: Any) -> str:
        if value not in META_UNCERTAINTIES:
            raise TuningError(
                f"hydra.sweeper.meta_uncertainty = {value!r}; allowed: {list(META_UNCERTAINTIES)}"
            )
        return str(value)

    @staticmethod
    def _acquisition(value: Any, thresholds: list[float] | None) -> str:
        if value not in ACQUISITIONS:
            raise TuningError(
                f"hydra.sweeper.acquisition = {value!r}; allowed: {list(ACQUISITIONS)}"
            )
        if value == "requirements" and not thresholds:
            raise TuningError(
                "hydra.sweeper.acquisition = requirements scores the accuracy requirements: "
                "give hydra.sweeper.requirements.<quality objective> (at least one threshold)"
            )
        return str(value)

    @staticmethod
    def _weighting(value: Any) -> str:
        if value not in ("mean", "rank"):
            raise TuningError(f"hydra.sweeper.meta_weighting = {value!r}; allowed: mean, rank")
        return str(value)

    @staticmethod
    def _anchors(
        space: DiscreteSpace, settings: dict[str, Any], app_config: Any
    ) -> tuple[int, int]:
        anchors, estimate = settings.get("anchors"), settings.get("cost_estimate")
        if anchors is not None:
            if len(anchors) != 2:
                raise TuningError(
                    "hydra.sweeper.anchors: [[lowest-computation overrides], "
                    "[highest-computation overrides]]"
                )
            indices = []
            for overrides in anchors:
                configuration = {}
                for item in overrides:
                    name, _, value = str(item).partition("=")
                    if name not in space.names:
                        raise TuningError(f"anchor override {item!r}: {name!r} is not a param")
                    options = space.values[space.names.index(name)]
                    match = [o for o in options if _override_value(o) == value]
                    if not match:
                        raise TuningError(
                            f"anchor {item!r} is outside the space: {name} in {list(options)}"
                        )
                    configuration[name] = match[0]
                try:
                    indices.append(space.index(configuration))
                except ValueError as error:
                    raise TuningError(f"anchor {overrides}: {error}") from None
            return indices[0], indices[1]
        if estimate is None:
            raise TuningError("hydra.sweeper: give anchors or cost_estimate")
        function = _function("cost_estimate", estimate)
        costs = np.array([float(function(c, app_config)) for c in space.configurations()])
        return int(np.argmin(costs)), int(np.argmax(costs))


def _function(key: str, path: Any) -> Any:
    """The function named by ``hydra.sweeper.<key>`` (a dotted path), or a TuningError."""
    module, _, name = str(path).rpartition(".")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as error:
        raise TuningError(f"hydra.sweeper.{key} = {path!r}: {error}") from None


class Journal:
    """Append-only JSON lines, flushed and fsync'd per evaluation."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.entries: list[dict[str, Any]] = []
        if path.is_file():
            damaged = False
            for number, line in enumerate(path.read_text().splitlines(), start=1):
                if not line.strip():
                    continue
                try:
                    self.entries.append(json.loads(line))
                except json.JSONDecodeError:  # a line cut by a kill: that evaluation reruns
                    log.warning("%s:%d is incomplete; dropping it", path, number)
                    damaged = True
            if damaged:  # rewrite without it, so that appends start on a fresh line
                tmp = path.with_name(f".{path.name}.tmp")
                tmp.write_text("".join(json.dumps(e) + "\n" for e in self.entries))
                os.replace(tmp, path)

    def append(self, entry: dict[str, Any]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a") as stream:
            stream.write(json.dumps(entry) + "\n")
            stream.flush()
            os.fsync(stream.fileno())
        self.entries.append(entry)

    @property
    def next_job(self) -> int:
        return 1 + max((e["job"] for e in self.entries), default=-1)


class TuningSweep:
    def __init__(self, settings: SweepSettings, launcher: Any, config: Any) -> None:
        self.settings, self.launcher, self.config = settings, launcher, config
        self.sweep_dir = Path(config.hydra.sweep.dir)
        self.journal = Journal(self.sweep_dir / "journal.jsonl")

    def _propose(self, tuner: Instance, order: list[int]) -> list[int]:
        s = self.settings
        if s.method == "bo":
            return tuner.ask(s.batch_size)
        if s.method in PROPOSERS:
            anchors = [a for a in tuner.anchors if a not in tuner.done]
            if anchors:  # the baselines start from the anchors too (normalisation needs them)
                return anchors[: s.batch_size]
            picks: list[int] = []
            for _ in range(s.batch_size):  # a batch: each pick believed evaluated (not told)
                pick = PROPOSERS[s.method](tuner)
                if pick is None:
                    break
                picks.append(pick)
                tuner.failed.add(pick)  # reserved while the batch is proposed
            tuner.failed.difference_update(picks)
            return picks
        return [i for i in order if i not in tuner.done][: s.batch_size]

    def run(self, arguments: list[str]) -> dict[str, Any]:
        s = self.settings
        configurations = s.space.configurations()
        job = self.journal.next_job
        estimates, results = [], []
        progress = self._progress(min(s.max_evals, len(configurations)))
        for number, instance_overrides in enumerate(s.instances):
            transfer = s.meta and s.method == "bo"
            rank = transfer and s.meta_weighting == "rank"
            tuner = Instance(
                s.space,
                s.objectives,
                s.anchors,
                seed=s.seed + number,
                prior=meta_prior(estimates) if transfer and not rank else None,
                sources=list(estimates) if rank else None,
                meta_uncertainty=s.meta_uncertainty,
                acquisition_kind=s.acquisition,
                requirements=s.thresholds,
                fallback=s.fallback,
                known_cost=s.known_costs if s.method == "bo" else None,
            )
            rng = np.random.default_rng(s.seed + number)
            rest = [i for i in rng.permutation(len(configurations)) if i not in s.anchors]
            order = list(s.anchors) + [
                int(i) for i in (rest if s.method == "random" else sorted(rest))
            ]
            history = []
            for entry in self.journal.entries:  # replay
                if entry["instance"] == number:
                    self._record(tuner, entry, replay=True)
                    history.append(entry)
            quiet = 0
            while len(tuner.done) < min(s.max_evals, len(configurations)):
                if s.convergence_tolerance > 0 and len(tuner.evaluated) > 2:
                    quiet = quiet + 1 if tuner.best_improvement() < s.convergence_tolerance else 0
                    if quiet >= s.convergence_patience:
                        log.info(
                            "instance %d converged after %d evaluations", number, len(tuner.done)
                        )
                        break
                picks = self._propose(tuner, order)
                picks = picks[: min(s.max_evals, len(configurations)) - len(tuner.done)]
                if not picks:
                    break
                batch = [
                    [*arguments, *instance_overrides]
                    + [f"{k}={_override_value(v)}" for k, v in configurations[p].items()]
                    for p in picks
                ]
                returns = self.launcher.launch(batch, initial_job_idx=job)
                for pick, overrides, ret in zip(picks, batch, returns, strict=True):
                    entry = self._entry(number, pick, job, overrides, ret)
                    job += 1
                    self._record(tuner, entry)
                    self.journal.append(entry)
                    history.append(entry)
                    progress.advance(1, level=number + 1, job=entry["job"], status=entry["status"])
                failures = sum(e["status"] != "ok" for e in history)
                if failures > s.max_failure_rate * max(len(history), 1) and len(history) >= 4:
                    raise TuningError(
                        f"instance {number}: {failures} of {len(history)} evaluations failed, "
                        f"more than max_failure_rate = {s.max_failure_rate}; last error: "
                        f"{next(e['error'] for e in reversed(history) if e['status'] != 'ok')}"
                    )
            progress.total -= max(min(s.max_evals, len(configurations)) - len(history), 0)
            estimates.append(tuner.function_estimate())
            results.append(
                instance_result(s, number, instance_overrides, tuner, history, configurations)
            )
            # after every instance: a long sweep's finished levels are readable
            write_results(self.sweep_dir, s, self.config, results)
        progress.close()
        return {"instances": results}

    def _progress(self, per_instance: int) -> Progress:
        """k of N evaluations with an ETA, a log line each; a resumed sweep says what it replayed.

        N is the budget (instances x max_evals); an instance that converges early takes its
        unused evaluations off N.
        """
        replayed = self.journal.entries
        if replayed:
            log.info(
                "resuming the sweep: %d evaluations replayed from %s (%d failed), not rerun",
                len(replayed),
                self.journal.path,
                sum(e["status"] != "ok" for e in replayed),
            )
        return Progress(
            per_instance * len(self.settings.instances),
            "tuning",
            "evaluations",
            initial=len(replayed),
            log_every_s=0.0,
            logger=log,
            bar=False,  # the jobs' own output goes to the terminal between the lines
        )

    def _entry(
        self, number: int, pick: int, job: int, overrides: list[str], ret: Any
    ) -> dict[str, Any]:
        from hydra.core.utils import JobStatus

        entry: dict[str, Any] = {
            "instance": number,
            "index": int(pick),
            "job": job,
            "overrides": overrides,
        }
        if ret.status != JobStatus.COMPLETED:
            entry.update(status="failed", error=repr(ret._return_value))
            return entry
        value = ret.return_value
        if not isinstance(value, dict):
            entry.update(
                status="failed", error=f"the task returned {value!r}, not a dict of objectives"
            )
            return entry
        values = {name: value.get(name) for name in self.settings.objectives}
        entry.update(status="ok", values=values)
        sems = evaluation_sems(value, self.settings.objectives)
        if sems:  # the task's standard errors (<objective>_sem), recorded with the answers
            entry["sems"] = sems
        return entry

    def _record(self, tuner: Instance, entry: dict[str, Any], replay: bool = False) -> None:
        if entry["status"] == "ok":
            try:
                tuner.tell(entry["index"], entry["values"])
                return
            except TuningError as error:
                entry.update(status="failed", error=str(error))
                entry.pop("values", None)
        if not replay:
            log.warning("job %d failed: %s", entry["job"], entry.get("error"))
        tuner.tell_failure(entry["index"])
