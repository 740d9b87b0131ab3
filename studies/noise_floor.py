"""How accurate learning from a noisy record can be at all: the Cramer-Rao bound of the value
weights on the recorded-data study's 3-state record, for estimators that see the trajectory a
segment at a time.

The record (``studies.recorded_data.probed_record``) gives the inputs ``u`` exactly and the
states ``y = x + e`` with white Gaussian noise ``e ~ N(0, sigma^2 I)``.  An estimator that knows
the model's form ``x' = A x + B u`` (12 unknowns) and treats every segment of ``segment`` seconds
as a trajectory of its own (its start state three more unknowns) has the Fisher information
``J^T J / sigma^2``, with ``J`` the sensitivity of the sampled states to the unknowns, from
the variational equations integrated by DOP853 along the recorded inputs (a cubic spline).  The
value weights are a function of (A, B) through python-control's ``care``; their covariance
is ``D F^-1 D^T`` with ``D`` its central differences.  Off-policy learning knows less (not even
the form of the model), so its error cannot be below this bound for the horizon its intervals
and smoothing window span.

The bound falls as the segments lengthen, the faster the more unstable the agent: a model error
grows as ``exp(2.18 t)`` through the unstable mode, so a long segment pins (A, B) ever more
tightly - information that only an output-error fit through the unstable open loop can use.

    python -m studies.noise_floor
"""

from __future__ import annotations

import control
import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from optcoord.model.records import Record
from studies.recorded_data import A3, B3, probed_record

__all__ = ["bound_table", "fisher_information", "median_bound", "value_weights"]

FloatArray = NDArray[np.float64]

UNKNOWNS = 12
"""The entries of A (9) and B (3)."""


def value_weights(a: FloatArray, b: FloatArray) -> FloatArray:
    """The quadratic basis's weights of ``care(a, b, I, 1)`` (``p_11, 2 p_12, 2 p_13, p_22,
    2 p_23, p_33``)."""
    p = control.care(a, b, np.eye(3), np.eye(1))[0]
    rows, cols = np.triu_indices(3)
    return np.asarray(np.where(rows == cols, 1.0, 2.0) * p[rows, cols], dtype=np.float64)


def _variational(t: FloatArray, u: FloatArray, x0: FloatArray) -> FloatArray:
    """The states (T, 3) and their sensitivities (T, 3, 15) to (A, B, x0) along inputs ``u``
    from ``x0`` at ``t[0]``."""
    spline = CubicSpline(t, u)

    def rhs(s: float, z: FloatArray) -> FloatArray:
        x, sens = z[:3], z[3:].reshape(3, 15)
        v = float(spline(s))
        d_sens = A3 @ sens
        d_sens[:, :9] += np.kron(np.eye(3), x)  # d(A x)/dA_ij = x_j e_i
        d_sens[:, 9:12] += v * np.eye(3)
        return np.concatenate([A3 @ x + B3[:, 0] * v, d_sens.ravel()])

    start = np.zeros((3, 15))
    start[:, 12:] = np.eye(3)
    sol = solve_ivp(
        rhs,
        (t[0], t[-1]),
        np.concatenate([x0, start.ravel()]),
        t_eval=t,
        rtol=1e-10,
        atol=1e-12,
        method="DOP853",
    )
    return np.asarray(sol.y.T, dtype=np.float64)


def fisher_information(record: Record, segment: int) -> FloatArray:
    """``J^T J`` (per unit ``1/sigma^2``) of the record's states cut into segments of
    ``segment`` steps, over (A, B) and each segment's start state (module docstring)."""
    pieces = []
    for part in record.episodes():
        t, x, u = record.t[part], record.x[part, 0, :], record.u[part, 0, 0]
        pieces += [(t, x, u, a) for a in range(0, t.size - segment, segment)]
    jac = np.zeros((len(pieces), segment + 1, 3, UNKNOWNS + 3 * len(pieces)))
    for k, (t, x, u, a) in enumerate(pieces):
        span = slice(a, a + segment + 1)
        z = _variational(t[span], u[span], x[a])
        sens = z[:, 3:].reshape(-1, 3, 15)
        jac[k, :, :, :UNKNOWNS] = sens[:, :, :UNKNOWNS]
        jac[k, :, :, UNKNOWNS + 3 * k : UNKNOWNS + 3 * k + 3] = sens[:, :, UNKNOWNS:]
    flat = jac.reshape(-1, jac.shape[-1])
    return np.asarray(flat.T @ flat, dtype=np.float64)


def median_bound(
    fisher: FloatArray, sigma: float, *, draws: int = 20000, seed: int = 0
) -> tuple[float, float]:
    """The bound's largest standard deviation of a weight, and the median of the largest
    absolute weight error, both relative to ``max |theta|``, at noise ``sigma``."""
    theta = value_weights(A3, B3)
    d = np.zeros((theta.size, UNKNOWNS))
    h = 1e-6
    for k in range(UNKNOWNS):
        da, db = np.zeros(9), np.zeros(3)
        (da if k < 9 else db)[k % 9] = h
        plus = value_weights(A3 + da.reshape(3, 3), B3 + db[:, None])
        minus = value_weights(A3 - da.reshape(3, 3), B3 - db[:, None])
        d[:, k] = (plus - minus) / (2 * h)
    inverse = np.linalg.inv(fisher)[:UNKNOWNS, :UNKNOWNS]
    cov = sigma**2 * d @ inverse @ d.T
    scale = float(np.abs(theta).max())
    rng = np.random.default_rng(seed)
    errors = np.abs(rng.multivariate_normal(np.zeros(theta.size), cov, draws)).max(axis=1)
    return float(np.sqrt(np.diag(cov)).max()) / scale, float(np.median(errors)) / scale


def bound_table(
    segments_s: tuple[float, ...] = (1.0, 2.0, 4.0), sigmas: tuple[float, ...] = (1e-3, 1e-2)
) -> list[dict[str, float]]:
    """The median bound for each segment length (seconds) and noise level, on the 4 x 16 s
    record at 2 ms."""
    record = probed_record(4, 16.0)
    step = float(record.t[1] - record.t[0])
    rows = []
    for seconds in segments_s:
        fisher = fisher_information(record, round(seconds / step))
        for sigma in sigmas:
            sd, median = median_bound(fisher, sigma)
            rows.append({"segment": seconds, "sigma": sigma, "sd": sd, "median": median})
    return rows


if __name__ == "__main__":
    for row in bound_table():
        print(
            f"segments of {row['segment']:g} s, sigma {row['sigma']:g}: median relative error "
            f">= {row['median']:.2e} (largest sd {row['sd']:.2e})"
        )
