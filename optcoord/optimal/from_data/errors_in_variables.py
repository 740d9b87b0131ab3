"""Least squares whose regressors are measured with noise: the corrections of learning from a
noisy record, and the error estimate of what it learns.

The interval equations of off-policy learning, ``a_k(x) w = b_k(x)``, are built from the
measured states ``y = x + e`` (after :class:`~optcoord.optimal.from_data.noise.Smoother`).  Plain
least squares on ``a_k(y), b_k(y)`` is biased twice: each feature's mean moves
(``E[y^2] = x^2 + sigma^2``), and the noise of the regressors enters the normal matrix
(``E[a^T a] = a_x^T a_x + Cov``: the attenuation of errors-in-variables).  Both are corrected
for a known (or estimated) noise variance, to second order in the noise:

- **means** (:func:`corrected`): ``f(y) - 1/2 sum_j v_j d^2 f / dy_j^2`` at every sample, by
  central differences of step ``sqrt(v_j)``.  Exact for features of degree <= 3 in each state
  (quadratic bases with linear policies), ``O(v^2)`` otherwise;
- **the normal matrix** (:func:`row_covariances`): to first order the noise of row ``k`` is
  ``sum_m S_k[m] e~_m``, with ``S_k[m]`` the row's derivatives with respect to the smoothed
  states at its samples, so ``Cov_k = sum_{m, m'} S_k[m] R(m - m') S_k[m']^T`` with ``R`` the
  smoothed noise's autocorrelation; bias-compensated least squares solves
  ``(sum_k a_k^T a_k - Cov_AA) w = sum_k a_k^T b_k - Cov_Ab``.  Only each row's own
  covariance enters, so the rows may overlap.

The error estimate (:func:`jackknife`) is the delete-one-block jackknife over contiguous blocks
of rows: its standard deviation of each weight, from which learning reports
``3 max_j sd(theta_j) / max_j |theta_j|``, the bound a ``converged`` status must meet.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import toeplitz

__all__ = [
    "BLOCKS",
    "REWEIGHTINGS",
    "corrected",
    "jackknife",
    "jackknife_spread",
    "lag_matrix",
    "relative_error",
    "reweighted",
    "row_covariances",
    "solve_normal",
    "weighted_blocks",
]

FloatArray = NDArray[np.float64]

BLOCKS = 20
"""Blocks of the jackknife."""

REWEIGHTINGS = 2
"""Reweightings of the generalised least squares."""


def corrected(
    function: Callable[[FloatArray], FloatArray], states: FloatArray, variance: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The second-order unbiased value of ``function`` (T, S) -> (T, P) at the true states
    from the measured ``states``, and its Jacobian (T, P, S), for noise of ``variance`` (S,)
    per column (zero: the column is exact and its Jacobian column is zero).  The Jacobian is
    the central difference of step ``sqrt(v_j)``: exact to degree 2, ``f' + v f''' / 6`` for a
    cubic - the order that the first-order covariance neglects anyway.

    Examples
    --------
    >>> y = np.array([[1.0], [2.0]])
    >>> value, jac = corrected(lambda x: x**2, y, np.array([0.25]))
    >>> value[:, 0].tolist(), jac[:, 0, 0].tolist()  # y^2 - v, 2 y
    ([0.75, 3.75], [2.0, 4.0])
    """
    base = np.asarray(function(states), dtype=np.float64)
    value = base.copy()
    jacobian = np.zeros((*base.shape, states.shape[1]))
    for j in np.flatnonzero(variance > 0):
        step = float(np.sqrt(variance[j]))
        shift = np.zeros(states.shape[1])
        shift[j] = step
        plus = np.asarray(function(states + shift), dtype=np.float64)
        minus = np.asarray(function(states - shift), dtype=np.float64)
        value -= 0.5 * (plus - 2.0 * base + minus)  # v_j / step^2 = 1
        jacobian[..., j] = (plus - minus) / (2.0 * step)
    return value, jacobian


def lag_matrix(autocorrelation: FloatArray, length: int) -> FloatArray:
    """``R(m - m')`` for ``m, m' = 0 .. length - 1`` (length, length) from a filter's
    ``autocorrelation`` (2 W - 1,), zero beyond the filter."""
    width = (autocorrelation.size + 1) // 2
    column = np.zeros(length)
    near = min(length, width)
    column[:near] = autocorrelation[width - 1 : width - 1 + near]
    return np.asarray(toeplitz(column), dtype=np.float64)


def row_covariances(sensitivity: FloatArray, lags: FloatArray, variance: FloatArray) -> FloatArray:
    """``Cov_k`` (K, P, P) of rows whose sensitivities to the smoothed states at their samples
    are ``sensitivity`` (K, L, P, S), for white noise of ``variance`` (S,) smoothed by a filter
    whose :func:`lag_matrix` (L, L) is ``lags`` (module docstring).

    Examples
    --------
    One row, the difference of a state at its two ends, unsmoothed noise of variance 2:

    >>> sens = np.zeros((1, 3, 1, 1))
    >>> sens[0, 0], sens[0, 2] = -1.0, 1.0
    >>> row_covariances(sens, lag_matrix(np.array([1.0]), 3), np.array([2.0])).tolist()
    [[[4.0]]]
    """
    k, length, p, s = sensitivity.shape
    spread = np.matmul(lags, sensitivity.reshape(k, length, p * s)).reshape(k, length, p, s)
    out = np.zeros((k, p, p))
    for j in np.flatnonzero(variance > 0):  # batched matrix products (BLAS), not einsum
        out += variance[j] * np.matmul(sensitivity[..., j].transpose(0, 2, 1), spread[..., j])
    return out


def weighted_blocks(
    augmented: FloatArray, covariances: FloatArray, weights: FloatArray
) -> list[FloatArray]:
    """The bias-compensated normal matrices ``sum_k w_k (m_k m_k^T - Cov_k)`` of
    :data:`BLOCKS` contiguous blocks of the rows ``augmented`` (K, P + 1)."""
    blocks = []
    for chunk in np.array_split(np.arange(augmented.shape[0]), BLOCKS):
        rows = augmented[chunk] * np.sqrt(weights[chunk])[:, None]
        blocks.append(rows.T @ rows - np.einsum("k,kpq->pq", weights[chunk], covariances[chunk]))
    return blocks


def reweighted(
    augmented: FloatArray, covariances: FloatArray
) -> tuple[FloatArray | None, list[FloatArray]]:
    """Bias-compensated least squares weighted by each row's equation-noise variance
    ``[w; -1]^T Cov_k [w; -1]`` at the previous estimate (feasible generalised least squares:
    equal weights, then :data:`REWEIGHTINGS` reweightings; weights floored at 1e-3 of the
    median's).  The weights and their blocks (None when a system is not positive definite)."""
    weights = np.ones(augmented.shape[0])
    blocks = weighted_blocks(augmented, covariances, weights)
    solved = solve_normal(sum(blocks[1:], blocks[0].copy()))
    for _ in range(REWEIGHTINGS):
        if solved is None:
            break
        full = np.append(solved, -1.0)
        spread = np.einsum("p,kpq,q->k", full, covariances, full)
        spread = np.maximum(spread, 1e-3 * np.median(spread))
        trial = weighted_blocks(augmented, covariances, np.median(spread) / spread)
        again = solve_normal(sum(trial[1:], trial[0].copy()))
        if again is None:
            break
        solved, blocks = again, trial
    return solved, blocks


def solve_normal(normal: FloatArray) -> FloatArray | None:
    """The weights of the augmented normal matrix ``[[A^T A, A^T b], [., .]]`` (P + 1, P + 1),
    or None when its regressor part is not positive definite (the noise covers a direction
    of the excitation)."""
    gram, rhs = normal[:-1, :-1], normal[:-1, -1]
    sym = 0.5 * (gram + gram.T)
    try:
        factor = np.linalg.cholesky(sym)
    except np.linalg.LinAlgError:
        return None
    solved = np.linalg.solve(factor.T, np.linalg.solve(factor, rhs))
    return np.asarray(solved, dtype=np.float64)


def jackknife(blocks: list[FloatArray]) -> FloatArray | None:
    """Standard deviations of the weights of ``sum(blocks)`` (augmented normal matrices of
    contiguous blocks of rows) by the delete-one-block jackknife; None when a reduced system
    cannot be solved."""
    total = sum(blocks[1:], blocks[0].copy())
    leave_out = []
    for block in blocks:
        solved = solve_normal(total - block)
        if solved is None:
            return None
        leave_out.append(solved)
    return jackknife_spread(leave_out)


def jackknife_spread(leave_out: list[FloatArray]) -> FloatArray:
    """The jackknife standard deviations ``sqrt((g - 1) / g sum (w_(-k) - mean)^2)`` of the
    ``g`` leave-one-block-out estimates."""
    stacked = np.stack(leave_out)
    g = len(leave_out)
    spread = (g - 1) / g * np.sum((stacked - stacked.mean(axis=0)) ** 2, axis=0)
    return np.asarray(np.sqrt(spread), dtype=np.float64)


def relative_error(theta: FloatArray, sd: FloatArray | None) -> float:
    """``3 max sd / max |theta|`` (infinite without a jackknife)."""
    if sd is None:
        return float("inf")
    return float(3.0 * sd.max() / max(float(np.abs(theta).max()), 1e-300))
