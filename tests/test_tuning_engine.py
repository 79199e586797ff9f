"""One tuning instance (ask/tell): anchors first, normalisation, EHVI picks, the dictionary
rule, bad evaluations, batches; and the meta prior on a toy knob space with a known optimum."""

from __future__ import annotations

import numpy as np
import pytest

from enead.tuning.engine import Instance, TuningError, meta_prior
from enead.tuning.surrogate import DiscreteSpace

SPACE = DiscreteSpace.of({"model": ["small", "medium", "large"], "skip": list(range(6))})
COST = {"small": 1.0, "medium": 3.0, "large": 9.0}
QUALITY = {"small": 0.50, "medium": 0.65, "large": 0.76}


def evaluate(configuration, shift=0.0):
    """A toy detector: cost falls with skipped frames, accuracy falls a little."""
    model, skip = configuration["model"], configuration["skip"]
    return {
        "flops": COST[model] / (skip + 1),
        "nds": QUALITY[model] - 0.012 * skip - shift * (model == "small"),
    }


def instance(**kwargs):
    configurations = SPACE.configurations()
    low = SPACE.index({"model": "small", "skip": 5})
    high = SPACE.index({"model": "large", "skip": 0})
    return Instance(
        SPACE, {"flops": "minimize", "nds": "maximize"}, (low, high), **kwargs
    ), configurations


def run(tuner, configurations, budget, shift=0.0):
    for _ in range(budget):
        picks = tuner.ask()
        if not picks:
            break
        tuner.tell(picks[0], evaluate(configurations[picks[0]], shift))
    return tuner


def test_space_enumerates_and_indexes_every_configuration():
    configurations = SPACE.configurations()
    assert len(configurations) == 18
    assert all(SPACE.index(c) == i for i, c in enumerate(configurations))
    with pytest.raises(ValueError, match="skip = 7 is outside"):
        SPACE.index({"model": "small", "skip": 7})
    with pytest.raises(ValueError, match="empty"):
        DiscreteSpace.of({})


def test_anchors_come_first_and_normalise_to_the_corners():
    tuner, configurations = instance()
    assert tuner.ask(2) == list(tuner.anchors)
    for index in tuner.anchors:
        tuner.tell(index, evaluate(configurations[index]))
    _, points = tuner.observed()
    np.testing.assert_allclose(points, [[0.0, 1.0], [1.0, 0.0]])


def test_never_repeats_and_reaches_the_exhaustive_dictionary():
    thresholds = [0.60, 0.65, 0.70, 0.74, 0.80]
    tuner, configurations = instance(seed=3)
    run(tuner, configurations, budget=18)
    assert len(tuner.evaluated) == 18 and tuner.ask() == []
    oracle = tuner.dictionary(thresholds)  # everything evaluated: the exhaustive answer
    # by hand: lowest flops meeting each threshold; 0.80 is unreachable -> the highest anchor
    for threshold, index in oracle.items():
        meeting = [i for i, c in enumerate(configurations) if evaluate(c)["nds"] >= threshold]
        want = (
            min(meeting, key=lambda i: (evaluate(configurations[i])["flops"], i))
            if meeting
            else tuner.anchors[1]
        )
        assert index == want, threshold


def test_ehvi_finds_more_hypervolume_than_random_search():
    from enead.tuning.ehvi import hypervolume
    from enead.tuning.engine import REFERENCE

    bo, rnd = [], []
    for seed in range(8):
        tuner, configurations = instance(seed=seed)
        run(tuner, configurations, budget=8)
        bo.append(hypervolume(tuner.observed()[1], REFERENCE))
        random_search, _ = instance(seed=seed)
        others = [i for i in range(18) if i not in random_search.anchors]
        rng = np.random.default_rng(seed)
        for index in [*random_search.anchors, *rng.permutation(others)[:6]]:
            random_search.tell(int(index), evaluate(configurations[int(index)]))
        rnd.append(hypervolume(random_search.observed()[1], REFERENCE))
    assert np.median(bo) > np.median(rnd)


def test_bad_evaluations_name_the_objective():
    tuner, _ = instance()
    for values, message in (
        ({"flops": 1.0}, "no value for objective 'nds'"),
        ({"flops": 1.0, "nds": float("nan")}, "'nds' = nan is not finite"),
        ({"flops": "x", "nds": 0.5}, "'flops' = 'x' is not a number"),
    ):
        with pytest.raises(TuningError, match=message):
            tuner.tell(0, values)
    with pytest.raises(TuningError, match="exactly two"):
        Instance(SPACE, {"flops": "minimize"}, (0, 1))
    with pytest.raises(TuningError, match="'best'"):
        Instance(SPACE, {"flops": "best", "nds": "maximize"}, (0, 1))
    with pytest.raises(TuningError, match="anchors"):
        Instance(SPACE, {"flops": "minimize", "nds": "maximize"}, (0, 99))


def test_a_batch_is_distinct_configurations():
    tuner, configurations = instance(seed=1)
    for index in tuner.ask(2):
        tuner.tell(index, evaluate(configurations[index]))
    batch = tuner.ask(4)
    assert len(batch) == len(set(batch)) == 4 and not set(batch) & tuner.evaluated


def test_meta_prior_is_the_mean_of_previous_estimates_and_predicts_before_data():
    first, configurations = instance(seed=0)
    run(first, configurations, budget=18)
    estimate = first.function_estimate()
    prior = meta_prior([estimate, estimate + 0.1])
    np.testing.assert_allclose(prior, estimate + 0.05)
    assert meta_prior([]) is None
    second, _ = instance(seed=0, prior=estimate)
    for index in second.ask(2):
        second.tell(index, evaluate(configurations[index], shift=0.02))
    mean, _ = second.predict()
    # With only the anchors seen, the prediction is the prior corrected near the anchors.
    far = [i for i in range(18) if configurations[i]["model"] == "medium"]
    np.testing.assert_allclose(mean[far], estimate[far], atol=0.35)


def test_own_data_uncertainty_keeps_an_exact_prior_from_making_the_model_certain():
    """An exact prior leaves residuals of zero: the residual forest is certain everywhere,
    while "own_data" keeps the spread of a forest on the observations alone."""
    truth, configurations = instance(seed=0)
    for index in range(len(configurations)):
        truth.tell(index, evaluate(configurations[index]))
    exact = truth.function_estimate()  # the true normalised function, every point observed
    residual, _ = instance(seed=0, prior=exact)
    own, _ = instance(seed=0, prior=exact, meta_uncertainty="own_data")
    alone, _ = instance(seed=0)  # the same observations, no prior
    for tuner in (residual, own, alone):
        for index in tuner.ask(2) + [3, 9]:
            tuner.tell(index, evaluate(configurations[index]))
    residual_mean, residual_std = residual.predict()
    own_mean, own_std = own.predict()
    _, alone_std = alone.predict()
    np.testing.assert_allclose(own_mean, residual_mean)  # the spread changes, not the mean
    np.testing.assert_allclose(residual_mean, exact, atol=1e-9)
    assert residual_std.max() < 1e-4
    np.testing.assert_allclose(own_std, np.maximum(residual_std, alone_std))
    assert own_std.max() > 0.05
    with pytest.raises(TuningError, match="meta_uncertainty = 'wide'; allowed"):
        instance(seed=0, meta_uncertainty="wide")


@pytest.mark.parametrize("method", ["heuristic", "rl"])
def test_baselines_never_repeat_and_cover_the_space(method):
    from enead.tuning.baselines import PROPOSERS

    tuner, configurations = instance(seed=2)
    for index in tuner.ask(2):  # the anchors
        tuner.tell(index, evaluate(configurations[index]))
    while (pick := PROPOSERS[method](tuner)) is not None:
        assert pick not in tuner.done
        tuner.tell(pick, evaluate(configurations[pick]))
    assert len(tuner.evaluated) == 18


def test_heuristic_walks_to_neighbours_of_the_front():
    from enead.tuning.baselines import _neighbours, heuristic

    tuner, configurations = instance()
    for index in tuner.ask(2):
        tuner.tell(index, evaluate(configurations[index]))
    low = tuner.anchors[0]  # small, skip 5: its neighbours are small/4 and medium/5
    assert sorted(_neighbours(tuner, low)) == sorted(
        [SPACE.index({"model": "small", "skip": 4}), SPACE.index({"model": "medium", "skip": 5})]
    )
    assert heuristic(tuner) in _neighbours(tuner, low)


def test_rank_weighting_trusts_sources_that_order_the_observations():
    from enead.tuning.engine import discordant_share, rank_weighted_prior

    observed = np.array([[0.0, 1.0], [0.2, 0.7], [0.5, 0.4], [1.0, 0.0]])
    indices = np.array([0, 1, 2, 3])
    good = np.zeros((6, 2))
    good[:4] = observed * 0.5 + 0.1  # same order, other scale
    reversed_ = np.zeros((6, 2))
    reversed_[:4] = observed[::-1]
    assert discordant_share(good[:4, 0], observed[:, 0]) == 0.0
    assert discordant_share(reversed_[:4, 0], observed[:, 0]) == 1.0
    np.testing.assert_allclose(rank_weighted_prior([good, reversed_], indices, observed), good)
    assert rank_weighted_prior([reversed_], indices, observed) is None
    # two equally good sources: the paper's average
    np.testing.assert_allclose(
        rank_weighted_prior([good, good + 0.2], indices, observed), good + 0.1
    )


def test_a_requirement_none_meets_gets_the_paper_fallback_or_the_most_accurate():
    from enead.tuning.engine import dictionary_answers

    objectives = {"flops": "minimize", "nds": "maximize"}
    # key: (flops, nds); key 3 is the highest-computation anchor, key 1 the most accurate
    seen = {0: (1.0, 0.50), 1: (4.0, 0.66), 2: (2.0, 0.66), 3: (9.0, 0.60)}
    observations = [(k, {"flops": f, "nds": q}) for k, (f, q) in seen.items()]
    paper = dictionary_answers(observations, objectives, [0.55, 0.7], 3, "highest_cost")
    assert paper == {0.55: 2, 0.7: 3}  # met: the cheapest meeting it; unmet: the anchor
    accurate = dictionary_answers(observations, objectives, [0.55, 0.7], highest=3)
    assert accurate == {0.55: 2, 0.7: 2}  # the default: the best NDS (0.66), the cheaper
    with pytest.raises(TuningError, match="allowed: \\['highest_cost', 'most_accurate'\\]"):
        dictionary_answers(observations, objectives, [0.7], 3, "cheapest")


def test_a_known_cost_is_used_exactly_and_only_quality_is_modelled():
    """Instance.known_cost: the cost column of predict() is every configuration's own cost,
    normalised as observations are, with no spread; the quality column is the forest's as
    without it. A cost vector of the wrong length or with a NaN is refused by name."""
    configurations = SPACE.configurations()
    cost = np.array([evaluate(c)["flops"] for c in configurations])
    known, _ = instance(known_cost=cost)
    modelled, _ = instance()
    for tuner in (known, modelled):  # the same evaluations for both
        for index in [*tuner.anchors, 2, 7, 9, 14]:
            tuner.tell(index, evaluate(configurations[index]))
    mean, std = known.predict()
    normalised = np.array([known.normalise(evaluate(c))[0] for c in configurations])
    np.testing.assert_array_equal(mean[:, 0], normalised)
    assert not std[:, 0].any()
    modelled_mean, modelled_std = modelled.predict()
    np.testing.assert_array_equal(mean[:, 1], modelled_mean[:, 1])
    np.testing.assert_array_equal(std[:, 1], modelled_std[:, 1])
    assert np.abs(modelled_mean[:, 0] - normalised).max() > 0.01  # the forest's cost is not
    for bad in (cost[:-1], np.where(np.arange(len(cost)) == 3, np.nan, cost)):
        with pytest.raises(TuningError, match="known_cost"):
            instance(known_cost=bad)


def test_ehvi_over_a_known_cost_is_the_expected_improvement_of_quality_alone():
    """With the cost known, EHVI is a one-dimensional expectation over the quality: checked
    against brute force (the hypervolume improvement of the point at each quality, averaged
    by Gauss-Hermite quadrature of the Gaussian), independent of the strip formula."""
    from enead.tuning.ehvi import ehvi, hypervolume

    front, reference = np.array([[0.1, 0.8], [0.3, 0.5], [0.6, 0.2]]), np.array([1.0, 1.0])
    base = hypervolume(front, reference)
    nodes, weights = np.polynomial.hermite_e.hermegauss(200)
    rng = np.random.default_rng(3)
    for cost, quality, spread in zip(
        rng.uniform(-0.1, 1.1, 40),
        rng.uniform(-0.2, 1.2, 40),
        rng.uniform(0.02, 0.4, 40),
        strict=True,
    ):
        got = ehvi([[cost, quality]], [[0.0, spread]], front, reference)[0]
        improvement = [
            hypervolume(np.vstack([front, [cost, quality + spread * z]]), reference) - base
            for z in nodes
        ]
        want = float(np.dot(weights, improvement) / np.sqrt(2 * np.pi))
        assert got == pytest.approx(want, abs=2e-4)
