"""One tuning instance as an ask/tell loop (the paper's Algorithm 1, one level).

Two objectives: the first is the cost (computation), the second the quality (accuracy), each
to minimise or maximise. The two anchors (lowest- and highest-computation configurations)
are evaluated first; every objective is then min-max normalised with them,

    n(v) = (v - v(anchor_low)) / (v(anchor_high) - v(anchor_low)),

and turned into a minimisation coordinate (n for a minimised objective, 1 - n for a maximised
one), so both anchors sit at (0, 1) and (1, 0) and the reference point is (1.1, 1.1).

Surrogate: one random forest per objective (surrogate.Forest). Without a prior it is fitted to
the normalised observations. With a meta prior (the average of the normalised objective
functions of the instances tuned before, paper eq. "f_meta"), the forest is fitted to the
residuals observation - prior, so the prediction starts as the prior and each observation
corrects it where it lands: the instance's own data take over as they arrive. The spread is
the residual forest's (``meta_uncertainty="residual"``) or, with ``"own_data"``, the larger of
that and the spread of a forest on the instance's own observations alone (SMAC's default,
as the paper initialises sigma^2): the prior moves the mean but never makes the model surer
than its own data do.

Acquisition over every configuration not yet evaluated: exact 2-D EHVI (ehvi.py, the paper's,
the default) or, with ``acquisition="requirements"``, the expected reduction of the
dictionary's loss summed over the accuracy requirements (requirement_gain.py: it scores only
what the dictionary asks, the cheapest configuration meeting each requirement). A batch of
q > 1 is chosen by the Kriging believer: each pick is assumed to return its predicted mean and
the model refitted before the next pick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from enead.tuning.ehvi import ehvi, hypervolume, pareto_front
from enead.tuning.requirement_gain import requirement_gain, requirement_losses
from enead.tuning.surrogate import DiscreteSpace, Forest

REFERENCE = np.array([1.1, 1.1])
DIRECTIONS = ("minimize", "maximize")


# What the dictionary answers for a requirement that no evaluated configuration meets: the
# paper's rule (the highest-computation configuration), or the most accurate one evaluated.
FALLBACKS = ("highest_cost", "most_accurate")
# Where a meta prior's surrogate takes its spread from (see the module docstring).
META_UNCERTAINTIES = ("residual", "own_data")
# What the next configuration maximises: EHVI (the paper's) or the requirements' expected gain.
ACQUISITIONS = ("ehvi", "requirements")


class TuningError(ValueError):
    """A bad tuning setup or evaluation; the message names what is wrong."""


def dictionary_answers(
    observations: list[tuple[Any, dict[str, float]]],
    objectives: dict[str, str],
    thresholds: list[float],
    highest: Any,
    fallback: str = "most_accurate",
) -> dict[float, Any]:
    """The configuration dictionary's rule over (key, values) observations, keys sortable
    (ties: the lower key): per threshold of the quality objective the lowest-cost one that
    meets it; when none does, the best quality observed (ties: lower cost; the default, the
    paper's intent) or, with ``fallback="highest_cost"``, ``highest`` (the
    highest-computation anchor, the paper's literal rule)."""
    if fallback not in FALLBACKS:
        raise TuningError(f"fallback = {fallback!r}; allowed: {list(FALLBACKS)}")
    cost, quality = objectives
    maximise = objectives[quality] == "maximize"
    cost_sign = 1.0 if objectives[cost] == "minimize" else -1.0
    quality_sign = -1.0 if maximise else 1.0
    result = {}
    for threshold in thresholds:
        meeting = [
            (key, values)
            for key, values in observations
            if (values[quality] >= threshold if maximise else values[quality] <= threshold)
        ]
        best = min(meeting, key=lambda o: (cost_sign * o[1][cost], o[0]), default=None)
        if best is not None:
            result[threshold] = best[0]
        elif fallback == "most_accurate" and observations:
            result[threshold] = min(
                observations,
                key=lambda o: (quality_sign * o[1][quality], cost_sign * o[1][cost], o[0]),
            )[0]
        else:
            result[threshold] = highest
    return result


def answer_margins(
    observations: list[tuple[Any, dict[str, float]]],
    objectives: dict[str, str],
    answers: dict[float, Any],
) -> dict[float, float | None]:
    """Per threshold, how far its answer's observed quality clears it (negative: a fallback
    that misses it), in the quality's units and direction; None for an answer not among
    the observations."""
    quality = list(objectives)[1]
    sign = 1.0 if objectives[quality] == "maximize" else -1.0
    values = {key: v[quality] for key, v in observations}
    return {t: (sign * (values[key] - t) if key in values else None) for t, key in answers.items()}


@dataclass
class Observation:
    index: int
    values: dict[str, float]


@dataclass
class Instance:
    space: DiscreteSpace
    objectives: dict[str, str]  # ordered: cost first, quality second
    anchors: tuple[int, int]  # (lowest-computation, highest-computation) configuration indices
    seed: int = 0
    prior: NDArray | None = None  # (N, 2) normalised minimisation coordinates, or None
    # meta_weighting "rank": the earlier instances' estimates, weighted anew at every ask by
    # how well each ranks this instance's observations (rank_weighted_prior); overrides prior.
    sources: list[NDArray] | None = None
    meta_uncertainty: str = "residual"  # or "own_data": see the module docstring
    # the cost objective's value of every configuration where it is known before evaluation
    # (raw units, (N,)): used exactly, with no spread, instead of a forest's prediction
    known_cost: NDArray | None = None
    acquisition_kind: str = "ehvi"  # one of ACQUISITIONS
    # the quality objective's accuracy requirements (raw units): what "requirements" scores
    requirements: list[float] | None = None
    fallback: str = "most_accurate"  # the dictionary's rule for an unmet requirement
    history: list[Observation] = field(default_factory=list)
    failed: set[int] = field(default_factory=set)  # evaluations that failed: never re-asked

    def __post_init__(self) -> None:
        if len(self.objectives) != 2:
            raise TuningError(
                f"objectives: exactly two (cost, then quality) are supported, got "
                f"{list(self.objectives)}"
            )
        for name, direction in self.objectives.items():
            if direction not in DIRECTIONS:
                raise TuningError(f"objective {name!r}: {direction!r}; allowed {list(DIRECTIONS)}")
        self.features = self.space.features()
        size = len(self.features)
        low, high = self.anchors
        if not (0 <= low < size and 0 <= high < size) or low == high:
            raise TuningError(
                f"anchors {self.anchors}: two different configurations of 0..{size - 1}"
            )
        if self.meta_uncertainty not in META_UNCERTAINTIES:
            raise TuningError(
                f"meta_uncertainty = {self.meta_uncertainty!r}; allowed: {list(META_UNCERTAINTIES)}"
            )
        self._check_acquisition()
        if self.prior is not None and np.shape(self.prior) != (size, 2):
            raise TuningError(f"prior has shape {np.shape(self.prior)}, expected ({size}, 2)")
        if self.known_cost is not None:
            self.known_cost = np.asarray(self.known_cost, dtype=float)
            if self.known_cost.shape != (size,) or not np.all(np.isfinite(self.known_cost)):
                raise TuningError(
                    f"known_cost: one finite cost per configuration ({size}), got shape "
                    f"{self.known_cost.shape}"
                )

    def _check_acquisition(self) -> None:
        if self.acquisition_kind not in ACQUISITIONS:
            raise TuningError(
                f"acquisition = {self.acquisition_kind!r}; allowed: {list(ACQUISITIONS)}"
            )
        if self.fallback not in FALLBACKS:
            raise TuningError(f"fallback = {self.fallback!r}; allowed: {list(FALLBACKS)}")
        if self.acquisition_kind == "requirements" and not self.requirements:
            raise TuningError(
                "acquisition = 'requirements' needs the quality objective's requirements "
                "(at least one threshold)"
            )

    # -- bookkeeping -------------------------------------------------------------------------
    @property
    def evaluated(self) -> set[int]:
        return {o.index for o in self.history}

    @property
    def done(self) -> set[int]:
        """Configurations not to propose again: evaluated or failed."""
        return self.evaluated | self.failed

    def tell_failure(self, index: int) -> None:
        if index in self.anchors:
            raise TuningError(
                f"anchor configuration {index} failed: without both anchors the objectives "
                "cannot be normalised"
            )
        self.failed.add(int(index))

    def tell(self, index: int, values: dict[str, Any]) -> None:
        """Record an evaluation; a missing, NaN or non-number objective is refused by name."""
        checked = {}
        for name in self.objectives:
            value = values.get(name)
            if value is None:
                raise TuningError(f"the evaluation returned no value for objective {name!r}")
            if isinstance(value, bool) or not isinstance(value, int | float | np.number):
                raise TuningError(f"objective {name!r} = {value!r} is not a number")
            if not math.isfinite(float(value)):
                raise TuningError(f"objective {name!r} = {value} is not finite")
            checked[name] = float(value)
        if index in self.evaluated:
            raise TuningError(f"configuration {index} was already evaluated")
        self.history.append(Observation(int(index), checked))

    def _anchor_values(self) -> tuple[dict[str, float], dict[str, float]] | None:
        by_index = {o.index: o.values for o in self.history}
        low, high = self.anchors
        if low in by_index and high in by_index:
            return by_index[low], by_index[high]
        return None

    def normalise(self, values: dict[str, float]) -> NDArray:
        """Minimisation coordinates of raw objective values (anchors must be evaluated)."""
        anchors = self._anchors_evaluated()
        return np.array([self._coordinate(name, values[name], anchors) for name in self.objectives])

    def normalise_cost(self, cost: NDArray) -> NDArray:
        """Raw costs (any shape) as the minimisation coordinate normalise() gives the cost."""
        return self._coordinate(next(iter(self.objectives)), cost, self._anchors_evaluated())

    def _anchors_evaluated(self) -> tuple[dict[str, float], dict[str, float]]:
        anchors = self._anchor_values()
        if anchors is None:
            raise TuningError("normalisation needs both anchors evaluated")
        return anchors

    def _coordinate(self, name: str, value, anchors) -> NDArray:
        low, high = anchors
        span = high[name] - low[name]
        n = (value - low[name]) / (span if span != 0 else 1.0)
        return n if self.objectives[name] == "minimize" else 1.0 - n

    def observed(self) -> tuple[NDArray, NDArray]:
        indices = np.array([o.index for o in self.history], dtype=int)
        points = np.array([self.normalise(o.values) for o in self.history]).reshape(-1, 2)
        return indices, points

    # -- the model ---------------------------------------------------------------------------
    def predict(self, extra: list[tuple[int, NDArray]] = ()) -> tuple[NDArray, NDArray]:
        """Mean and standard deviation (N, 2) of every configuration's normalised objectives."""
        indices, points = self.observed()
        if extra:
            indices = np.concatenate([indices, [i for i, _ in extra]])
            points = np.vstack([points, [p for _, p in extra]])
        prior = self.prior
        if self.sources:
            prior = rank_weighted_prior(self.sources, indices, points)
        base = prior[indices] if prior is not None else 0.0
        means, stds = [], []
        for column in range(2):
            if column == 0 and self.known_cost is not None:
                cost = self.normalise_cost(self.known_cost)
                means.append(cost)
                stds.append(np.zeros_like(cost))  # known: EHVI integrates over quality alone
                continue
            forest = Forest(self.seed).fit(self.features[indices], (points - base)[:, column])
            mean, variance = forest.predict(self.features)
            if prior is not None:
                mean = mean + prior[:, column]
                if self.meta_uncertainty == "own_data":
                    own = Forest(self.seed).fit(self.features[indices], points[:, column])
                    variance = np.maximum(variance, own.predict(self.features)[1])
            means.append(mean)
            stds.append(np.sqrt(variance))
        return np.column_stack(means), np.column_stack(stds)

    def requirement_bounds(self) -> NDArray:
        """The requirements as bounds on the quality's minimisation coordinate (met: <=)."""
        quality = list(self.objectives)[1]
        anchors = self._anchors_evaluated()
        return np.array([self._coordinate(quality, t, anchors) for t in self.requirements or []])

    def acquisition(self, extra: list[tuple[int, NDArray]] = ()) -> NDArray:
        """The acquisition of every configuration, EHVI or the requirements' expected gain
        (evaluated and already chosen ones get -inf)."""
        mean, std = self.predict(extra)
        _, points = self.observed()
        front = np.vstack([points] + [p for _, p in extra]) if extra else points
        if self.acquisition_kind == "requirements":
            values = requirement_gain(mean, std, front, self.requirement_bounds(), self.fallback)
        else:
            values = ehvi(mean, std, front, REFERENCE)
        taken = list(self.done) + [i for i, _ in extra]
        values[taken] = -np.inf
        return values

    def ask(self, count: int = 1) -> list[int]:
        """The next ``count`` configurations: the anchors first, then by EHVI."""
        if count < 1:
            raise TuningError(f"batch size {count}: ask for at least one configuration")
        free = len(self.features) - len(self.done)
        count = min(count, free)
        picks = [a for a in self.anchors if a not in self.done][:count]
        if len(picks) == count or self._anchor_values() is None:
            return picks
        believed: list[tuple[int, NDArray]] = []
        while len(picks) < count:
            scores = self.acquisition(believed)
            best = int(np.flatnonzero(scores == scores.max())[0])  # ties: lowest index
            picks.append(best)
            if len(picks) < count:  # Kriging believer: assume the predicted mean comes back
                mean, _ = self.predict(believed)
                believed.append((best, mean[best]))
        return picks

    def best_improvement(self) -> float:
        """The largest acquisition over the unevaluated configurations, relative to what it
        improves: the current hypervolume (EHVI) or the requirements' summed loss."""
        if len(self.done) >= len(self.features):
            return 0.0
        _, points = self.observed()
        if self.acquisition_kind == "requirements":
            losses, _ = requirement_losses(points, self.requirement_bounds(), self.fallback)
            scale = float(losses.sum())
        else:
            scale = hypervolume(points, REFERENCE)
        return float(self.acquisition().max()) / max(scale, 1e-12)

    # -- results -----------------------------------------------------------------------------
    def pareto(self) -> list[Observation]:
        _, points = self.observed()
        front = {tuple(p) for p in pareto_front(points)}
        return [o for o, p in zip(self.history, points, strict=True) if tuple(p) in front]

    def dictionary(
        self, thresholds: list[float], fallback: str = "most_accurate"
    ) -> dict[float, int]:
        """Per threshold of the quality objective: the lowest-cost evaluated configuration that
        meets it; when none does, the most accurate one evaluated (the default), or the
        highest-computation configuration (``fallback="highest_cost"``, the paper's rule)."""
        return dictionary_answers(
            [(o.index, o.values) for o in self.history],
            self.objectives,
            thresholds,
            self.anchors[1],
            fallback,
        )

    def function_estimate(self) -> NDArray:
        """This instance's normalised objective function over every configuration: observed
        values where evaluated, the model's mean elsewhere (the next instance's meta input)."""
        mean, _ = self.predict()
        indices, points = self.observed()
        mean[indices] = points
        return mean


def meta_prior(estimates: list[NDArray]) -> NDArray | None:
    """The paper's meta-surrogate: the average of the previous instances' normalised
    objective functions (None for the first instance)."""
    return np.mean(estimates, axis=0) if estimates else None


def discordant_share(predicted: NDArray, observed: NDArray) -> float:
    """Share of pairs of observations that ``predicted`` orders the other way round."""
    n = len(observed)
    if n < 2:
        return 0.5
    i, j = np.triu_indices(n, k=1)
    return float(np.mean((predicted[i] < predicted[j]) != (observed[i] < observed[j])))


def rank_weighted_prior(
    sources: list[NDArray], indices: NDArray, points: NDArray
) -> NDArray | None:
    """A ranking-weighted meta prior (RGPE / ResTune style, simplified): each earlier
    instance's estimate is weighted by w = max(0, 1 - 2 d), d its share of discordant pairs on
    this instance's observations (both objectives pooled): 1 for a source that orders them
    perfectly, 0 for one no better than chance. Equal weights give the paper's average; no
    useful source gives no prior."""
    weights = []
    for source in sources:
        d = np.mean([discordant_share(source[indices, c], points[:, c]) for c in range(2)])
        weights.append(max(0.0, 1.0 - 2.0 * d))
    if sum(weights) <= 0.0:
        return None
    return sum(w * s for w, s in zip(weights, sources, strict=True)) / sum(weights)
