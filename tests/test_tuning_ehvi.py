"""Exact 2-D EHVI against brute force: deterministic limits and a Monte Carlo estimate."""

from __future__ import annotations

import numpy as np
import pytest

from enead.tuning.ehvi import ehvi, hypervolume, pareto_front

FRONT = np.array([[0.1, 0.8], [0.3, 0.5], [0.6, 0.2], [0.5, 0.6]])  # the last is dominated
REF = np.array([1.0, 1.0])


def test_pareto_front_and_hypervolume_by_hand():
    assert pareto_front(FRONT).tolist() == [[0.1, 0.8], [0.3, 0.5], [0.6, 0.2]]
    # strips: [0.1, 0.3) x 0.2 + [0.3, 0.6) x 0.5 + [0.6, 1.0) x 0.8
    assert hypervolume(FRONT, REF) == pytest.approx(0.2 * 0.2 + 0.3 * 0.5 + 0.4 * 0.8)


def test_tiny_spread_is_the_hypervolume_improvement_of_the_mean():
    rng = np.random.default_rng(0)
    means = rng.uniform(0.0, 1.1, (50, 2))
    got = ehvi(means, np.full_like(means, 1e-9), FRONT, REF)
    base = hypervolume(FRONT, REF)
    want = [hypervolume(np.vstack([FRONT, m]), REF) - base for m in means]
    np.testing.assert_allclose(got, want, atol=1e-7)


def test_matches_a_monte_carlo_estimate():
    rng = np.random.default_rng(1)
    means = np.array([[0.2, 0.3], [0.7, 0.7], [0.05, 0.95], [1.2, 0.1]])
    stds = np.array([[0.1, 0.2], [0.3, 0.05], [0.02, 0.1], [0.4, 0.4]])
    base = hypervolume(FRONT, REF)
    got = ehvi(means, stds, FRONT, REF)
    for mean, std, value in zip(means, stds, got, strict=True):
        draws = rng.normal(mean, std, (20_000, 2))
        improvements = np.array([hypervolume(np.vstack([FRONT, d]), REF) - base for d in draws])
        standard_error = improvements.std() / np.sqrt(len(draws))
        assert value == pytest.approx(improvements.mean(), abs=4 * standard_error + 1e-6)


def test_empty_front_is_the_expected_dominated_box():
    got = ehvi([[0.5, 0.5]], [[1e-9, 1e-9]], np.zeros((0, 2)), REF)
    assert got[0] == pytest.approx(0.25)
