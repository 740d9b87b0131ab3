"""Policy evaluation for policy iteration: the regression of report (29) or of the integral
Bellman equation (33)/(37) (Algorithm 1), solved by batch least squares (38) or by Kaczmarz
sweeps (31), with the diagnostics that decide whether the evaluation was solved.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from optcoord.interrupts import raise_if_interrupted
from optcoord.optimal.model_based.pi_settings import PISettings
from optcoord.optimal.residuals import Residuals

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = ["evaluation_regression", "kaczmarz_target", "solve_evaluation"]

FloatArray = NDArray[np.float64]


def kaczmarz_target(s: PISettings) -> float:
    """How close to the fixed point of its sweeps a Kaczmarz estimate must come:
    ``min(evaluation_tolerance, sqrt(epsilon) / 10)`` (an estimate no finer than the stopping
    rule of the iteration could never let the weights stop)."""
    return min(s.evaluation_tolerance, 0.1 * float(np.sqrt(s.epsilon)))


def evaluation_regression(
    res: Residuals,
    i: int,
    policies: Sequence[ca.Function],
    states: FloatArray,
    s: PISettings,
    rng: np.random.Generator,
    theta: Sequence[FloatArray] | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Rows and targets of agent i's least-squares problem (one row per sample).

    ``theta``: the policies are the improved ones (30) with these weights - the regression
    Functions (and CVODES integrators) are then built once
    (:meth:`~optcoord.optimal.residuals.Residuals.improved_regression`,
    :meth:`~optcoord.optimal.residuals.Residuals.improved_integral`) and evaluated at them.
    """
    if s.method == "model":
        if theta is None:
            regression = res.evaluation_regression(i, policies).map(states.shape[0])
            rows, targets = regression(states.T)
        else:
            regression = res.improved_regression(i).map(states.shape[0])
            rows, targets = regression(states.T, np.concatenate(theta))
        return np.asarray(rows).T, np.asarray(targets).ravel()
    starts = states
    count = starts.shape[0]
    phases = np.random.default_rng(s.seed + 1).uniform(0, 2 * np.pi, (4 * res.ocp.n_agents, count))
    extra = () if theta is None else (np.concatenate(theta),)  # the weights, to every call

    def integral(horizon: float, probing: float) -> ca.Function:
        if theta is None:
            return res.integral_regression(i, policies, horizon, probing=probing)
        return res.improved_integral(i, horizon, probing=probing)

    psi_all, z_all = [], []
    if s.integral == "exact":
        single = integral(s.period, s.probing)
        step = single.map(count)
        current: Any = starts.T
        for _ in range(s.intervals):
            try:
                psi, z, end = step(current, phases, *extra)
            except RuntimeError:  # CVODES refuses a non-finite right-hand side
                raise_if_interrupted()
                psi, z, end = _sample_by_sample(single, current, phases, extra)
            psi_all.append(np.asarray(psi).T)
            z_all.append(np.asarray(z).ravel())
            current = end
    else:
        if s.probing > 0:
            raise ValueError("probing: combine probing noise with integral='exact'")
        flow = integral(s.period / s.steps, 0.0).map(count)
        feats = res.features(i).map(starts.shape[0])
        running = _cost_function(res, i, policies) if theta is None else res.improved_cost(i)
        cost = running.map(starts.shape[0])
        current = starts.T
        samples: list[Any]
        for _ in range(s.intervals):
            samples = [current]
            for _ in range(s.steps):
                samples.append(flow(current, phases, *extra)[2])
                current = samples[-1]
            r = np.stack([np.asarray(cost(c, *extra)).ravel() for c in samples])  # (steps+1, S)
            h = s.period / s.steps
            z_all.append(h * (0.5 * r[0] + r[1:-1].sum(axis=0) + 0.5 * r[-1]))
            psi_all.append((np.asarray(feats(samples[0])) - np.asarray(feats(samples[-1]))).T)
    return np.vstack(psi_all), np.concatenate(z_all)


def _sample_by_sample(
    single: ca.Function, current: Any, phases: FloatArray, extra: tuple[FloatArray, ...] = ()
) -> tuple[Any, ...]:
    """The mapped integral evaluated one trajectory at a time; a trajectory on which CVODES
    fails (the model overflowed) gets NaN outputs, reported by policy iteration as
    ``non_finite`` with its index and time."""
    columns: list[list[FloatArray]] = [[], [], []]
    states = np.asarray(current, dtype=np.float64)
    for k in range(states.shape[1]):
        try:
            outputs = [np.asarray(v) for v in single(states[:, k], phases[:, k], *extra)]
        except RuntimeError:
            raise_if_interrupted()
            failed = [np.full(single.size_out(j), np.nan) for j in range(3)]
            for j in range(3):  # this one and the rest: policy iteration stops at the first
                columns[j] += [failed[j].reshape(-1)] * (states.shape[1] - k)
            break
        for j in range(3):
            columns[j].append(outputs[j].reshape(-1))
    return tuple(np.column_stack(c) for c in columns)


def _cost_function(res: Residuals, i: int, policies: Sequence[ca.Function]) -> ca.Function:
    x = res.x
    inputs = [p(x) for p in policies]
    return ca.Function("r", [x], [res.ocp.running_cost(i, x, inputs[i], inputs)])


def solve_evaluation(
    rows: FloatArray, targets: FloatArray, s: PISettings, previous: FloatArray
) -> tuple[FloatArray, int, float, float, float, float] | None:
    """theta by batch least squares (38) or Kaczmarz sweeps (31); None when rank deficient.

    Returns theta, the rank and condition number of Xi^T Xi, the residual norm, the relative
    residual ``|Xi theta - z| / |z|`` and, for Kaczmarz, the estimated relative distance to
    the fixed point of its sweeps (0 for least squares; see :func:`_kaczmarz`).
    """
    sv = np.linalg.svd(rows, compute_uv=False)  # Xi's singular values; Xi^T Xi has their squares
    rank = int(np.sum(sv > s.rank_tolerance * sv.max())) if sv.size and sv.max() > 0 else 0
    if rank < rows.shape[1]:
        return None
    cond = float((sv.max() / sv.min()) ** 2)  # condition number of Xi^T Xi
    kaczmarz = 0.0
    if s.update == "least_squares":
        theta = np.asarray(np.linalg.lstsq(rows, targets, rcond=None)[0], dtype=np.float64)
    else:
        theta, kaczmarz = _kaczmarz(rows, targets, previous, s)
    norm = float(np.linalg.norm(rows @ theta - targets))
    relative = norm / max(float(np.linalg.norm(targets)), np.finfo(float).tiny)
    return theta, rank, cond, norm, relative, kaczmarz


def _kaczmarz(
    rows: FloatArray, targets: FloatArray, start: FloatArray, s: PISettings
) -> tuple[FloatArray, float]:
    """Normalised Kaczmarz (31), ``theta += psi (z - psi^T theta) / (1 + psi^T psi)``, swept
    over the samples until it reaches the fixed point of its sweeps.

    Cyclic Kaczmarz converges to the fixed point of one sweep (the least-squares solution only
    when the data are consistent).  After sweep k, with ``d_k = |theta_k - theta_{k-1}|`` and
    the observed rate ``rho = d_k / d_{k-1}``, the distance to that fixed point is about
    ``d_k rho / (1 - rho)``; sweeping stops when this, relative to ``1 + |theta|``, is at most
    :func:`kaczmarz_target`.  Returns theta and that estimate (``inf`` while the sweeps do not
    contract).
    """
    target = kaczmarz_target(s)
    theta = start.copy()
    previous_step, estimate = np.inf, np.inf
    for _ in range(s.max_sweeps):
        before = theta.copy()
        for psi, z in zip(rows, targets, strict=True):
            theta += psi * (z - psi @ theta) / (1.0 + psi @ psi)
        step = float(np.linalg.norm(theta - before))
        if step == 0.0:  # an exact fixed point
            return theta, 0.0
        if np.isfinite(previous_step):  # the rate needs two sweeps
            rate = step / previous_step
            estimate = (step * rate / (1.0 - rate) if rate < 1 else np.inf) / (
                1.0 + float(np.linalg.norm(theta))
            )
            if estimate <= target:
                return theta, estimate
        previous_step = step
    return theta, estimate
