"""Exact expected hypervolume improvement in two dimensions, for minimisation.

For independent Gaussian predictions (mu_1, s_1), (mu_2, s_2) of the two objectives and a
Pareto front p_1..p_n sorted by the first objective, the region a new point would add to the
dominated hypervolume (bounded by the reference point r) splits into vertical strips
S_i = [a_i, a_{i+1}) x (-inf, b_i) with a_0 = -inf, b_0 = r_2, a_{n+1} = r_1, a_i = p_i[0],
b_i = p_i[1] for i >= 1 (Yang, Emmerich, Deutz and Baeck, J. Glob. Optim. 2019). Then

    EHVI = sum_i  G(a_i, a_{i+1}; mu_1, s_1) * G(-inf, b_i; mu_2, s_2),
    G(l, u; mu, s) = psi(u) - psi(l),   psi(t) = (t - mu) Phi(z) + s phi(z),  z = (t - mu) / s,

so that G(l, u) = E[(u - max(l, Y))^+] = integral_l^u P(Y < t) dt: the expected width a point at
Y adds within [l, u) (psi' = Phi); psi(-inf) = 0. Independence makes the strip's expected area
the product. Exact, vectorised over candidates, O(n) per candidate.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.stats import norm


def pareto_front(points: NDArray) -> NDArray:
    """The non-dominated rows of ``points`` (minimisation), sorted by the first objective."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    order = np.lexsort((points[:, 1], points[:, 0]))
    front, best = [], np.inf
    for row in points[order]:
        if row[1] < best:
            front.append(row)
            best = row[1]
    return np.array(front).reshape(-1, 2)


def hypervolume(points: NDArray, reference: NDArray) -> float:
    """Area dominated by ``points`` and bounded by ``reference`` (minimisation)."""
    front = pareto_front(points)
    front = front[np.all(front < reference, axis=1)]
    if len(front) == 0:
        return 0.0
    widths = np.diff(np.append(front[:, 0], reference[0]))
    return float(np.sum(widths * (reference[1] - front[:, 1])))


def _psi(t: NDArray, mu: NDArray, s: NDArray) -> NDArray:
    lower_end = np.isneginf(t)
    t = np.where(lower_end, 0.0, t)  # psi(-inf) = 0; keep inf * 0 out of the arithmetic
    z = (t - mu) / s
    value = (t - mu) * norm.cdf(z) + s * norm.pdf(z)
    return np.where(lower_end, 0.0, value)


def ehvi(mean: NDArray, std: NDArray, front: NDArray, reference: NDArray) -> NDArray:
    """EHVI of candidates with predictions ``mean``, ``std`` (each (m, 2)) over ``front``."""
    mean = np.atleast_2d(np.asarray(mean, dtype=float))
    std = np.maximum(np.atleast_2d(np.asarray(std, dtype=float)), 1e-12)
    reference = np.asarray(reference, dtype=float)
    front = pareto_front(front)
    front = front[np.all(front < reference, axis=1)]
    a = np.concatenate([[-np.inf], front[:, 0], [reference[0]]])  # strip edges in objective 1
    b = np.concatenate([[reference[1]], front[:, 1]])  # strip tops in objective 2
    mu1, s1 = mean[:, :1], std[:, :1]
    mu2, s2 = mean[:, 1:], std[:, 1:]
    width = _psi(a[1:], mu1, s1) - _psi(a[:-1], mu1, s1)  # G(a_i, a_{i+1}; mu_1, s_1)
    height = _psi(b, mu2, s2)  # G(-inf, b_i; mu_2, s_2)
    return np.sum(width * height, axis=1)
