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


def test_matches_botorchs_analytic_ehvi():
    """botorch's ExpectedHypervolumeImprovement (Yang et al. 2019 over a box decomposition)
    is an independent implementation of the same closed form; botorch maximises, so costs,
    front and reference are negated."""
    import torch
    from botorch.acquisition.multi_objective import analytic as botorch_analytic
    from botorch.models.model import Model
    from botorch.posteriors import Posterior
    from botorch.utils.multi_objective.box_decompositions import NondominatedPartitioning

    rng = np.random.default_rng(2)
    means = rng.uniform(-0.1, 1.2, (200, 2))
    stds = rng.uniform(0.01, 0.5, (200, 2))

    class Predictions(Posterior):
        """Independent Gaussians per candidate, as EneAD's forests give (negated)."""

        def __init__(self, index):
            self.index = index.reshape(-1).long()

        @property
        def mean(self):
            return -torch.as_tensor(means)[self.index].reshape(-1, 1, 2)

        @property
        def variance(self):
            return torch.as_tensor(stds**2)[self.index].reshape(-1, 1, 2)

        device, dtype = torch.device("cpu"), torch.double

        def rsample(self, sample_shape=None):  # analytic EHVI never samples
            raise NotImplementedError

    class Table(Model):
        num_outputs = 2

        def posterior(self, X, output_indices=None, observation_noise=False, **kwargs):
            return Predictions(X)

    for front in (FRONT, np.array([[0.5, 0.5]]), np.array([[0.0, 0.9], [0.9, 0.0]])):
        partitioning = NondominatedPartitioning(
            ref_point=-torch.as_tensor(REF), Y=-torch.as_tensor(front)
        )
        acquisition = botorch_analytic.ExpectedHypervolumeImprovement(
            Table(), ref_point=(-REF).tolist(), partitioning=partitioning
        )
        want = acquisition(torch.arange(len(means), dtype=torch.double).reshape(-1, 1, 1))
        got = ehvi(means, stds, front, REF)
        np.testing.assert_allclose(got, want.detach().numpy(), rtol=1e-9, atol=1e-12)
