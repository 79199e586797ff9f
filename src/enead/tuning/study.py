"""The paper's tuning figures, driving the engine in-process on one exhaustive table.

``python -m enead.tuning.study [--seeds 10] [--max-evals 60] [--smoke]`` evaluates every
configuration of the knob space on every level once (cached; the same evaluation as
``+experiment=tune``), then replays the tuning methods against that table, so each "evaluation"
is a table look-up and many seeds are cheap:

- tuning curves: heuristic, rl, random and bo without meta from scratch (bo with EHVI, the
  paper's, and with the requirement-aware acquisition, ``bo_requirements``); per iteration
  the normalised computation of the incumbent configurations (the dictionary's answers, cost min-max
  normalised with the instance's anchors) averaged over the accuracy requirements, mean and
  spread over seeds of the mean over levels (the paper's "Normalized C-C");
- transfer: every level after the first tuned with the meta prior of the levels before it
  (the paper's mean, and rank-weighted) against the same level from scratch; the transfer
  curve is level 2's;
- evaluations until each method's dictionary equals the exhaustive one (median over seeds),
  and paired differences between methods with 95 % bootstrap intervals (by level and seed);
- the table of configurations per level at the default requirement (A6 = 0.74).

Writes CSVs, PNGs and a markdown summary into ``--out`` (default outputs/tuning_study/).
Every figure is emulated.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from enead.tuning.baselines import PROPOSERS
from enead.tuning.engine import Instance, meta_prior
from enead.tuning.study_measures import (
    FALLBACK,
    OBJECTIVES,
    anchors,
    draw_noise,
    evaluations_to_oracle,
    evaluations_to_tolerance,
    exhaustive_answers,
    normalised_cc,
)
from enead.tuning.study_report import write_study
from enead.tuning.surrogate import DiscreteSpace

log = logging.getLogger(__name__)


def table_key(identity: list[Any], redraw: int, settings: Any) -> str:
    """The cache key of a table: its inputs (``identity``), the redraw and the composed
    evaluation's draws (not only the overrides that name them, so that a changed default
    cannot hit an old table); a single-draw table of the run's own draws keeps the key it
    always had."""
    identity = list(identity)
    if redraw:
        identity.append({"redraw": redraw})
    if settings.draws > 1 or settings.target_sem is not None:
        identity.append({"draws": [settings.draws, settings.target_sem, settings.max_draws]})
    return hashlib.sha256(json.dumps(identity).encode()).hexdigest()[:16]


def build_table(overrides: list[str], workers: int, redraw: int = 0) -> dict[str, Any]:
    """Every configuration on every level: {space, levels: {level: [[flops_per_s, nds]...]}}.

    ``redraw`` > 0 seeds the detector emulators' random draws with the run's seed + redraw
    (the scenarios and their levels stay the run's): the same evaluation drawn anew, which
    measures how much of a configuration's NDS is the draw."""
    from enead.perception.configuration import Configuration
    from enead.tuning.experiment import TuningInputs
    from enead.utils.run import write_json_atomic

    inputs = TuningInputs.compose(overrides, workers, "the tuning study")
    cfg, groups, settings = inputs.cfg, inputs.groups, inputs.settings
    knobs = dict(groups["knobs"].knobs)
    configurations = DiscreteSpace.of(knobs).configurations()
    identity = [
        [r.sha256 for r in inputs.records],
        inputs.levels.data["kind_levels"],
        knobs,
        cfg.seed,
        overrides,
    ]
    path = inputs.cache_dir / "tuning_tables" / f"{table_key(identity, redraw, settings)}.json"
    if path.is_file():
        return json.loads(path.read_text())
    table: dict[str, Any] = {"knobs": knobs, "levels": {}}
    for level in range(1, inputs.levels.count + 1):
        evaluator = inputs.evaluator(level, seed=cfg.seed + redraw)
        start = time.perf_counter()
        results = evaluator.evaluate_many(
            [Configuration.from_knobs(c, groups["perception"]) for c in configurations], workers
        )
        log.info(
            "level %d: %d configurations in %.0f s",
            level,
            len(results),
            time.perf_counter() - start,
        )
        table["levels"][str(level)] = [[r.flops_per_s, r.vehicle_nds] for r in results]
        if settings.draws > 1:  # each configuration's NDS standard error over its draws
            table.setdefault("sems", {})[str(level)] = [r.vehicle_nds_sem for r in results]
    table["thresholds"] = list(groups["accuracy"].thresholds.values())
    write_json_atomic(path, table)
    return table


def replay(
    method: str,
    space: DiscreteSpace,
    values: np.ndarray,
    seed: int,
    budget: int,
    prior: np.ndarray | None = None,
    sources: list[np.ndarray] | None = None,
    meta_uncertainty: str = "residual",
    known_cost: bool = False,
    thresholds: list[float] | None = None,
) -> Instance:
    """One instance tuned against the table by ``method`` for ``budget`` evaluations (with
    the meta prior ``prior``, or the rank-weighted ``sources``); ``known_cost``: the table's
    cost column given to the instance as known (Instance.known_cost), not modelled;
    ``thresholds``: the requirements ``bo_requirements`` scores (the study's fallback)."""
    tuner = Instance(
        space,
        OBJECTIVES,
        anchors(values),
        seed=seed,
        prior=prior,
        sources=sources or None,
        meta_uncertainty=meta_uncertainty,
        known_cost=values[:, 0] if known_cost else None,
        acquisition_kind=BO_ACQUISITIONS.get(method, "ehvi"),
        requirements=thresholds,
        fallback=FALLBACK,
    )
    rng = np.random.default_rng(seed)
    order = [int(i) for i in rng.permutation(len(values))]
    while len(tuner.done) < min(budget, len(values)):
        if len(tuner.done) < 2:
            pick = tuner.anchors[len(tuner.done)]
        elif method in BO_ACQUISITIONS:
            pick = tuner.ask(1)[0]
        elif method in PROPOSERS:
            pick = PROPOSERS[method](tuner)
        else:  # random
            pick = next(i for i in order if i not in tuner.done)
        tuner.tell(pick, {"flops_per_s": values[pick, 0], "vehicle_nds": values[pick, 1]})
    return tuner


# bo's acquisition per method name: EHVI (the paper's) or the requirement-aware one (#26)
BO_ACQUISITIONS = {"bo": "ehvi", "bo_requirements": "requirements"}
METHODS = ("heuristic", "rl", "bo", "bo_requirements", "random")  # from scratch, every level
# bo from scratch, the paper's mean prior (with either spread), rank-weighted; and the
# requirement-aware bo from scratch and with the mean prior
VARIANTS = ("scratch", "meta", "meta_own_data", "rank", "requirements", "requirements_meta")
# CI sizes: 8 short clips, 2 levels, linear filling only (no trained predictor needed)
SMOKE_OVERRIDES = [
    "tune.dataset.count=8",
    "tune.dataset.duration_s=4.0",
    "levels.count=2",
    "levels.draws=2",
    "levels.workers=1",
    "knobs.knobs.interpolation=[linear]",
    "knobs.knobs.skip=[0,1,2,3]",
]


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.redraws < 0:
        parser.error(f"--redraws {args.redraws}: give 0 or more")
    if args.draws < 1:
        parser.error(f"--draws {args.draws}: give 1 or more")
    if args.target_sem is not None and (args.target_sem <= 0 or args.draws < 2):
        parser.error(f"--target-sem {args.target_sem}: give a value > 0 and --draws >= 2")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    overrides = SMOKE_OVERRIDES if args.smoke else []
    if args.levels:
        overrides = [*overrides, f"levels.file={args.levels}"]
    if args.draws > 1:  # one draw keeps the tables' cache keys as they were
        overrides = [*overrides, f"tune.draws={args.draws}"]
    if args.target_sem is not None:
        overrides = [*overrides, f"tune.target_sem={args.target_sem}"]
    table = build_table(overrides, args.workers)
    redrawn = [build_table(overrides, args.workers, redraw=k) for k in range(1, args.redraws + 1)]
    space = DiscreteSpace.of(table["knobs"])
    thresholds = args.thresholds or [float(t) for t in table["thresholds"]]
    levels = {int(k): np.array(v) for k, v in table["levels"].items()}
    noise = draw_noise([table, *redrawn], thresholds) if redrawn else {}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    budget = min(args.max_evals, len(space.configurations()))
    replays = Replays(space, levels, thresholds, noise, budget, known_cost=args.known_cost)
    for seed in range(args.seeds):
        replays.run_seed(seed)
        log.info("seed %d done", seed)
    reaches = {
        "exact": (replays.reach, replays.reach_meta),
        "tolerant": (replays.reach_tolerant, replays.reach_meta_tolerant),
    }
    command = " ".join(["python -m enead.tuning.study", *(sys.argv[1:] if argv is None else argv)])
    provenance = f"Made {time.strftime('%Y-%m-%d')} by `{command}`."
    write_study(
        out,
        replays.curves,
        reaches,
        replays.transfer,
        noise,
        budget,
        levels,
        space,
        thresholds,
        provenance,
    )
    return 0


@dataclass
class Replays:
    """Every method replayed against the table, seed by seed: tuning curves, evaluations to
    the exhaustive dictionary (exactly and within the draw noise) and the transfer."""

    space: DiscreteSpace
    levels: dict[int, NDArray]
    thresholds: list[float]
    noise: dict[int, dict]
    budget: int
    known_cost: bool = False  # every bo variant given the table's cost as known (#26 item 1)
    curves: dict[str, list] = field(default_factory=lambda: {m: [] for m in METHODS})
    reach: dict[str, list] = field(default_factory=lambda: {m: [] for m in METHODS})
    # the same, within the draw noise (evaluations_to_tolerance, the level's median std)
    reach_tolerant: dict[str, list] = field(default_factory=lambda: {m: [] for m in METHODS})
    transfer: dict[str, list] = field(default_factory=lambda: {v: [] for v in VARIANTS})
    reach_meta: dict[tuple[int, str], list] = field(default_factory=dict)
    reach_meta_tolerant: dict[tuple[int, str], list] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.oracles = {
            level: exhaustive_answers(values, self.thresholds)
            for level, values in self.levels.items()
        }

    def run_seed(self, seed: int) -> None:
        self._transfer(seed, self._from_scratch(seed))

    def _cc_curve(self, tuner: Instance, values: NDArray) -> list[float]:
        return [normalised_cc(tuner, values, self.thresholds, n) for n in range(2, self.budget + 1)]

    def _within_noise(self, tuner: Instance, level: int) -> int | None:
        values, std = self.levels[level], self.noise[level]["median_std"]
        return evaluations_to_tolerance(tuner, values, self.thresholds, std)

    def _replay(self, method: str, level: int, seed: int, **priors) -> Instance:
        return replay(
            method,
            self.space,
            self.levels[level],
            seed,
            self.budget,
            known_cost=self.known_cost,
            thresholds=self.thresholds,
            **priors,
        )

    def _from_scratch(self, seed: int) -> dict[str, dict[int, Instance]]:
        """Every method on every level from scratch; each bo acquisition's instances per
        level (the transfer compares with them)."""
        per_level = {m: [] for m in METHODS}
        scratch: dict[str, dict[int, Instance]] = {m: {} for m in BO_ACQUISITIONS}
        for level, values in self.levels.items():
            for method in METHODS:
                tuner = self._replay(method, level, seed)
                if method in BO_ACQUISITIONS:
                    scratch[method][level] = tuner
                per_level[method].append(self._cc_curve(tuner, values))
                self.reach[method].append(
                    evaluations_to_oracle(tuner, self.oracles[level], self.thresholds)
                )
                if self.noise:  # only measured with redraws
                    self.reach_tolerant[method].append(self._within_noise(tuner, level))
        for method in METHODS:  # one curve per seed: the mean over the levels
            self.curves[method].append(np.mean(per_level[method], axis=0).tolist())
        return scratch

    def _transfer(self, seed: int, scratch: dict[str, dict[int, Instance]]) -> None:
        """As the sweeper tunes the instances: level by level, each meta variant carrying the
        estimates of its own earlier levels (level 1 has none: bo from scratch)."""
        first = min(self.levels)
        estimate = scratch["bo"][first].function_estimate()
        carried = {"meta": [estimate], "meta_own_data": [estimate], "rank": [estimate]}
        carried["requirements_meta"] = [scratch["bo_requirements"][first].function_estimate()]
        for level in sorted(self.levels)[1:]:
            tuners = {
                "scratch": scratch["bo"][level],
                "requirements": scratch["bo_requirements"][level],
                **self._with_priors(level, seed, carried),
            }
            for name, tuner in tuners.items():
                self.reach_meta.setdefault((level, name), []).append(
                    evaluations_to_oracle(tuner, self.oracles[level], self.thresholds)
                )
                if self.noise:
                    self.reach_meta_tolerant.setdefault((level, name), []).append(
                        self._within_noise(tuner, level)
                    )
                if level == 2:
                    self.transfer[name].append(self._cc_curve(tuner, self.levels[level]))
            for name in carried:
                carried[name].append(tuners[name].function_estimate())

    def _with_priors(self, level: int, seed: int, carried: dict) -> dict[str, Instance]:
        """bo on one level with each meta variant's prior from its earlier levels."""
        return {
            "meta": self._replay("bo", level, seed, prior=meta_prior(carried["meta"])),
            "meta_own_data": self._replay(
                "bo",
                level,
                seed,
                prior=meta_prior(carried["meta_own_data"]),
                meta_uncertainty="own_data",
            ),
            "rank": self._replay("bo", level, seed, sources=list(carried["rank"])),
            "requirements_meta": self._replay(
                "bo_requirements", level, seed, prior=meta_prior(carried["requirements_meta"])
            ),
        }


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m enead.tuning.study",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--max-evals", type=int, default=60)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="outputs/tuning_study")
    parser.add_argument("--smoke", action="store_true", help="CI sizes (+smoke=ci)")
    parser.add_argument(
        "--known-cost",
        action="store_true",
        help="give every bo variant the table's cost as known (Instance.known_cost) instead "
        "of modelling it (the paper's form, the default)",
    )
    parser.add_argument(
        "--levels",
        default=None,
        help="a levels.json (+experiment=scenarios; make reproduce passes its own); default: "
        "the levels cut from the tuning dataset",
    )
    parser.add_argument(
        "--thresholds",
        type=_thresholds,
        default=None,
        help="accuracy requirements (vehicle NDS), comma-separated, each in (0, 1); default: "
        "A1..A8 of conf/accuracy (levels 3-4 meet none of them: give lower ones to see the "
        "transfer where the hard levels have a non-trivial dictionary)",
    )
    parser.add_argument(
        "--draws",
        type=int,
        default=1,
        help="emulator draws averaged per configuration's evaluation (tune.draws; default 1, "
        "the paper's single evaluation); the redraws then measure the averaged NDS's noise",
    )
    parser.add_argument(
        "--target-sem",
        type=float,
        default=None,
        help="tune.target_sem: the --draws are a pilot whose std sets each evaluation's "
        "draws (Stein's two-stage rule, at most tune.max_draws)",
    )
    parser.add_argument(
        "--redraws",
        type=int,
        default=2,
        help="tables drawn again with other detector seeds (default 2) to measure how much "
        "of each NDS is the draw; the reach within that noise is reported beside the exact",
    )
    return parser


def _thresholds(text: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give numbers separated by commas, for example 0.60,0.62,0.64"
        ) from None
    bad = [v for v in values if not 0.0 < v < 1.0]
    if not values or bad:
        raise argparse.ArgumentTypeError(
            f"{text!r}: every requirement is a vehicle NDS in (0, 1)"
            + (f"; not {bad}" if bad else "")
        )
    return sorted(set(values))


if __name__ == "__main__":
    raise SystemExit(main())
