"""The requirement-aware acquisition (#26 item 2): its closed form against the dictionary's
own rule (engine.dictionary_answers) applied to sampled outcomes, its known-cost and
certain limits, the Instance option and the sweeper setting."""

from __future__ import annotations

import numpy as np
import pytest

from enead.tuning.engine import Instance, TuningError, dictionary_answers
from enead.tuning.requirement_gain import UNMET_BASE, requirement_gain
from enead.tuning.surrogate import DiscreteSpace

# minimisation coordinates given to the dictionary rule as two minimised objectives: a
# requirement y_t is met where y <= y_t, exactly as the rule reads a minimised quality
OBJECTIVES = {"cost": "minimize", "quality": "minimize"}


def rule_loss(points: np.ndarray, bounds: np.ndarray, fallback: str) -> float:
    """The summed loss of the answers the dictionary's rule gives over ``points``: the
    answer's cost where it meets the requirement, else B + its quality above the bound
    (under the paper's fallback the highest-cost anchor's, fixed: B)."""
    observations = [(i, {"cost": c, "quality": y}) for i, (c, y) in enumerate(points)]
    answers = dictionary_answers(observations, OBJECTIVES, list(bounds), -1, fallback)
    total = 0.0
    for bound, answer in answers.items():
        if answer == -1:
            total += UNMET_BASE
            continue
        cost, quality = points[answer]
        total += cost if quality <= bound else UNMET_BASE + quality - bound
    return total


def monte_carlo_gain(mean, std, points, bounds, fallback, draws, rng):
    before = rule_loss(points, bounds, fallback)
    outcomes = rng.normal(mean, std, size=(draws, 2))
    reductions = [before - rule_loss(np.vstack([points, o]), bounds, fallback) for o in outcomes]
    return float(np.mean(reductions)), float(np.std(reductions) / np.sqrt(draws))


@pytest.mark.parametrize("fallback", ["most_accurate", "highest_cost"])
def test_the_closed_form_is_the_expected_reduction_under_the_dictionary_rule(fallback):
    """Random fronts, requirements (some met, some not) and candidates, with the cost
    modelled or known (std 0): the closed form equals the Monte Carlo mean of the loss
    reduction that dictionary_answers' own choice gives, within 4.5 standard errors (and
    1e-6: tails no sample reaches)."""
    rng = np.random.default_rng(11)
    for case in range(6):
        points = rng.uniform(0.0, 1.0, size=(5, 2))
        bounds = np.sort(rng.uniform(-0.2, 0.9, size=4))
        for candidate in range(4):
            mean = rng.uniform(-0.1, 1.0, size=2)
            std = np.array(
                [0.0 if candidate % 2 else rng.uniform(0.05, 0.3), rng.uniform(0.05, 0.4)]
            )
            got = requirement_gain(mean[None], std[None], points, bounds, fallback)[0]
            want, error = monte_carlo_gain(mean, std, points, bounds, fallback, 3000, rng)
            assert abs(got - want) <= 4.5 * error + 1e-6, (case, candidate, got, want, error)


def test_a_certain_candidate_gains_exactly_its_loss_reduction():
    """std 0 on both objectives: the gain is the rule's loss before minus after, exactly;
    a candidate that meets no requirement and is no more accurate gains nothing."""
    rng = np.random.default_rng(5)
    points = rng.uniform(0.0, 1.0, size=(6, 2))
    bounds = np.array([-0.1, 0.05, 0.3, 0.7])  # -0.1: met by no point
    for fallback in ("most_accurate", "highest_cost"):
        for candidate in rng.uniform(-0.1, 1.0, size=(30, 2)):
            got = requirement_gain(candidate[None], np.zeros((1, 2)), points, bounds, fallback)
            want = rule_loss(points, bounds, fallback) - rule_loss(
                np.vstack([points, candidate]), bounds, fallback
            )
            assert got[0] == pytest.approx(want, abs=1e-12)
    useless = np.array([[1.5, 2.0]])
    assert requirement_gain(useless, np.zeros((1, 2)), points, bounds)[0] == 0.0


SPACE = DiscreteSpace.of({"model": ["small", "medium", "large"], "skip": list(range(6))})


def toy(configuration):
    cost = {"small": 1.0, "medium": 3.0, "large": 9.0}[configuration["model"]]
    quality = {"small": 0.50, "medium": 0.65, "large": 0.76}[configuration["model"]]
    return {
        "flops": cost / (configuration["skip"] + 1),
        "nds": quality - 0.012 * configuration["skip"],
    }


def toy_instance(**kwargs):
    low = SPACE.index({"model": "small", "skip": 5})
    high = SPACE.index({"model": "large", "skip": 0})
    return Instance(SPACE, {"flops": "minimize", "nds": "maximize"}, (low, high), **kwargs)


def test_the_instance_asks_by_the_requirement_gain_and_refuses_bad_settings():
    """acquisition_kind="requirements": the engine's scores are requirement_gain over its own
    predictions and bounds (the requirements normalised as the quality is), the pick their
    argmax; the bounds are the thresholds' coordinates; names are checked at set-up."""
    configurations = SPACE.configurations()
    thresholds = [0.6, 0.7, 0.74]
    tuner = toy_instance(acquisition_kind="requirements", requirements=thresholds, seed=2)
    for index in [*tuner.anchors, 4, 9]:
        tuner.tell(index, toy(configurations[index]))
    bounds = tuner.requirement_bounds()
    np.testing.assert_allclose(
        bounds, [tuner.normalise({"flops": 1.0, "nds": t})[1] for t in thresholds]
    )
    mean, std = tuner.predict()
    want = requirement_gain(mean, std, tuner.observed()[1], bounds)
    got = tuner.acquisition()
    free = [i for i in range(len(configurations)) if i not in tuner.done]
    np.testing.assert_array_equal(got[free], want[free])
    assert np.all(np.isneginf(np.delete(got, free)))
    assert tuner.ask()[0] == free[int(np.argmax(want[free]))]
    assert tuner.best_improvement() > 0.0
    with pytest.raises(TuningError, match="acquisition = 'ucb'"):
        toy_instance(acquisition_kind="ucb", requirements=thresholds)
    with pytest.raises(TuningError, match="needs the quality objective's requirements"):
        toy_instance(acquisition_kind="requirements")


def test_either_acquisition_asks_each_configuration_once_until_the_space_is_done():
    """On the toy space, tuned to the end with each acquisition: a repeated ask would make
    tell() refuse it; both end with every configuration evaluated."""
    configurations = SPACE.configurations()
    thresholds = [0.55, 0.6, 0.65, 0.7, 0.74, 0.8]
    for kind in ("ehvi", "requirements"):
        tuner = toy_instance(acquisition_kind=kind, requirements=thresholds, seed=1)
        while picks := tuner.ask():
            tuner.tell(picks[0], toy(configurations[picks[0]]))
        assert len(tuner.evaluated) == len(configurations)
