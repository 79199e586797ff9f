"""The requirement-aware acquisition: the expected reduction of the dictionary's loss.

EHVI rewards hypervolume anywhere on the front; the configuration dictionary asks for less:
per accuracy requirement, the cheapest evaluated configuration that meets it, or, when none
does, the most accurate one (the default fallback). This acquisition scores a candidate by
how much evaluating it is expected to improve those answers, summed over the requirements.

In the engine's minimisation coordinates (cost c, quality y; both min-max normalised with the
anchors, a requirement t met where y <= y_t), one requirement's loss over the evaluated
points P is

    L_t(P) = min { c_p : y_p <= y_t }          when some point meets t,
             B + min_p y_p - y_t               when none does (B = 1.1, the reference point),

so that any answer meeting the requirement beats any that does not, cheaper beats dearer, and
among answers that miss it the more accurate one is better (the dictionary's rule, in one
number). For a candidate with independent Gaussian predictions c ~ N(mu_c, s_c) and
y ~ N(mu_y, s_y), the expected reduction L_t(P) - L_t(P + candidate) is, exactly,

    met:     Phi(z_t) * E[(L_t - c)^+]
    unmet:   Phi(z_t) * E[(L_t - c)^+]  +  E[(y_b - y) 1{y_t < y < y_b}]

with z_t = (y_t - mu_y) / s_y, y_b = min_p y_p, E[(a - c)^+] = (a - mu_c) Phi(z) + s_c phi(z)
(z = (a - mu_c) / s_c; max(0, a - mu_c) for a known cost, s_c = 0), and

    E[(y_b - y) 1{l < y < u}] = (y_b - mu_y) (Phi(z_u) - Phi(z_l)) + s_y (phi(z_u) - phi(z_l)).

With ``fallback="highest_cost"`` (the paper's literal rule) the answer to an unmet requirement
is the highest-cost anchor whatever else is evaluated: its loss is B and the second term is
dropped. The candidate's gain is the sum over the requirements. Exact, vectorised over
candidates; tested against a Monte Carlo estimate that applies the dictionary's own rule
(engine.dictionary_answers) to sampled outcomes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.stats import norm

UNMET_BASE = 1.1  # B: the loss of an unmet requirement starts above any normalised cost


def _gaussian_cdf_pdf(bound: NDArray, mean: NDArray, std: NDArray) -> tuple[NDArray, NDArray]:
    """Phi(z) and phi(z), z = (bound - mean) / std; a point mass (a step, 0) where std == 0."""
    certain = std <= 0.0
    z = np.where(certain, 0.0, (bound - mean) / np.where(certain, 1.0, std))
    cdf = np.where(certain, (mean <= bound).astype(float), norm.cdf(z))
    pdf = np.where(certain, 0.0, norm.pdf(z))
    return cdf, pdf


def expected_shortfall(bound: NDArray, mean: NDArray, std: NDArray) -> NDArray:
    """E[(bound - X)^+] for X ~ N(mean, std^2) (std 0: max(0, bound - mean))."""
    cdf, pdf = _gaussian_cdf_pdf(bound, mean, std)
    return (bound - mean) * cdf + std * pdf


def requirement_losses(
    points: NDArray, requirements: NDArray, fallback: str = "most_accurate"
) -> tuple[NDArray, NDArray]:
    """Per requirement (quality bound y_t): its loss L_t over ``points`` (N, 2) and whether
    some point meets it (unmet: B, plus the best quality's distance to the bound under the
    default fallback)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    cost, quality = points[:, 0], points[:, 1]
    meets = quality[None, :] <= requirements[:, None]
    met = meets.any(axis=1)
    cheapest = np.where(meets, cost[None, :], np.inf).min(axis=1)
    unmet = UNMET_BASE + (quality.min() - requirements if fallback == "most_accurate" else 0.0)
    return np.where(met, cheapest, unmet), met


def requirement_gain(
    mean: NDArray,
    std: NDArray,
    points: NDArray,
    requirements: NDArray,
    fallback: str = "most_accurate",
) -> NDArray:
    """Expected reduction of the summed requirement losses (module docstring) for every
    candidate: ``mean``/``std`` (M, 2) predictions in minimisation coordinates, ``points``
    (N, 2) the evaluated ones, ``requirements`` the quality bounds y_t (K,)."""
    mean, std = np.asarray(mean, dtype=float), np.asarray(std, dtype=float)
    requirements = np.asarray(requirements, dtype=float).reshape(-1)
    losses, met = requirement_losses(points, requirements, fallback)
    best_quality = float(np.asarray(points, dtype=float).reshape(-1, 2)[:, 1].min())
    mean_c, std_c = mean[:, :1], std[:, :1]  # (M, 1): broadcast over the requirements
    mean_y, std_y = mean[:, 1:], std[:, 1:]
    bounds = requirements[None, :]
    meets, pdf_t = _gaussian_cdf_pdf(bounds, mean_y, std_y)
    gain = meets * expected_shortfall(losses[None, :], mean_c, std_c)
    if fallback == "most_accurate":
        below_best, pdf_b = _gaussian_cdf_pdf(np.full_like(bounds, best_quality), mean_y, std_y)
        closer = (best_quality - mean_y) * (below_best - meets) + std_y * (pdf_b - pdf_t)
        gain = gain + np.where(met[None, :], 0.0, np.maximum(closer, 0.0))
    return gain.sum(axis=1)
