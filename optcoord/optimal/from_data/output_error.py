"""Output-error identification of linear agents from a noisy record: the maximum-likelihood
model ``x_i' = A_i x_i + B_i u_i`` under white noise on the recorded states.

The interval equations of :mod:`optcoord.optimal.from_data.off_policy` use the record a few
seconds at a time and need no model; under state noise their accuracy is capped by that
locality (``studies.noise_floor``: through an unstable mode a model error grows like
``exp(lambda t)``, and only a fit over whole episodes sees it).  For agents known to be linear
and time-invariant, this module fits the model itself over whole episodes, then policy
iteration (Algorithm 1) runs on the identified model: ``optcoord pi FILE --data REC
--algorithm output-error`` (:func:`optcoord.jobs.learn.identify_and_iterate`).

**The estimate.** With recorded ``y_k = x(t_k) + v_k`` (``v_k`` white, standard deviation
``sigma_j`` on state ``j``) and exact inputs, the likelihood is that of the constrained least
squares::

    minimise  sum_k |y_k - x_k|^2_W   over theta = (A, B) and the states x_k
    subject to x_{k+1} = F(theta) x_k + G0 u_k + Gh u_{k+1/2} + G1 u_{k+1}

per episode: the classical Runge-Kutta step of the linear agent, exact to ``(h lambda)^5 / 120``
per step, with ``u_{k+1/2}`` the quintic interpolation of the recorded inputs (over the six
nearest samples of the episode).  It is solved by variable projection: for given ``theta`` the
states are the solution of one sparse KKT system per episode (well conditioned however unstable
the agent, because every step is its own constraint), and ``scipy.optimize.least_squares``
minimises the projected residual over the ``n (n + m)`` entries of ``theta``, with its exact
Jacobian (the KKT system differentiated, on the same factorisation).  The start is least squares
on Savitzky-Golay derivatives; two passes, the second weighting each state by its estimated
noise.

**What comes with it.** The noise of each state (from the residuals, with the degrees of
freedom of the fit), the covariance of ``theta`` (Gauss-Newton, ``s^2 (J^T J)^{-1}``), and the
largest lag-one autocorrelation of the residuals within episodes: white noise leaves it near
0, a model that is not linear in the states and inputs leaves it near 1.  Statuses
(:data:`STATUSES`): ``identified``; ``not_converged`` (the solver's message); ``not_excited``
(some combination of the entries is not seen by the record, :data:`EXCITED`: the inputs were a
feedback of the states, without probing); ``model_inadequate``
(the residuals of a state are correlated and above :data:`RESOLVED` of its spread: the agent
is not linear, the sampling does not resolve its inputs, or they were not recorded exactly);
``too_short`` (fewer samples than unknowns).

**The discretisation's error.** The fit is repeated with the inputs interpolated by cubics (an
error ``3 (w h)^4 / 128`` of an input of frequency ``w`` against the quintic's
``5 (w h)^6 / 1024``); the change of ``theta`` bounds what the step and the interpolation do to
the model (``LinearFit.discretisation``), and the error estimate of
:mod:`optcoord.optimal.from_data.identified_pi` includes it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.signal import savgol_filter

from optcoord.model.records import Record
from optcoord.optimal.from_data.noise import uniform_step
from optcoord.results import Result

__all__ = [
    "CORRELATED",
    "EXCITED",
    "FLOOR",
    "RESOLVED",
    "STATUSES",
    "LinearFit",
    "identify_linear",
    "midpoint_inputs",
    "runge_kutta_maps",
]

FloatArray = NDArray[np.float64]

STATUSES = ("identified", "not_converged", "not_excited", "model_inadequate", "too_short")
"""Statuses of :class:`LinearFit`; only ``identified`` is a success."""

CORRELATED = 0.5
"""Lag-one autocorrelation of the residuals above which the model is inadequate."""

EXCITED = 1e-7
"""The smallest ratio of the least to the largest singular value of the Jacobian, its columns
scaled to unit norm, of an identified model: below it some combination of the entries moves
the fit by less than rounding does (the inputs are a feedback of the states)."""

RESOLVED = 1e-4
"""Correlated residuals up to this fraction of a state's spread are accepted as the
discretisation's (the step and the interpolation of the inputs; their effect on the model is
bounded by ``LinearFit.discretisation``); above it the model is inadequate."""

FLOOR = 1e-9
"""The smallest noise, as a fraction of a state's spread, that weights the second pass."""


@dataclass(frozen=True)
class LinearFit(Result):
    """One agent's identified model and what the record says of its accuracy.

    Attributes
    ----------
    agents : tuple of int
        The agents whose samples made it (one, or all the agents known to be identical).
    a, b : ndarray
        ``A`` (n, n) and ``B`` (n, m).
    covariance : ndarray
        Of ``theta = (A.ravel(), B.ravel())``, (n (n + m),) squared.
    noise : ndarray
        The estimated standard deviation of the noise on each state.
    autocorrelation : float
        The largest lag-one autocorrelation of a state's residuals.
    evaluations : int
        Projected residuals evaluated by the solver (each one sparse solve per episode).
    excitation : float
        The least over the largest singular value of the Jacobian with unit columns.
    systematic : float
        The largest residual RMS over its state's spread among the states whose residuals are
        correlated (0 when every state's are white).
    discretisation : ndarray
        The change of ``theta`` when the inputs are interpolated by cubics in place of
        quintics: a bound on the error of the step and the interpolation.
    """

    STATUSES: ClassVar[tuple[str, ...]] = STATUSES

    agents: tuple[int, ...]
    a: FloatArray
    b: FloatArray
    covariance: FloatArray
    noise: FloatArray
    autocorrelation: float
    evaluations: int
    excitation: float = float("nan")
    systematic: float = 0.0
    discretisation: FloatArray = field(default_factory=lambda: np.zeros(0))

    @property
    def theta(self) -> FloatArray:
        """``(A.ravel(), B.ravel())``, the order of ``covariance``."""
        return np.concatenate([self.a.ravel(), self.b.ravel()])


def runge_kutta_maps(
    a: FloatArray, b: FloatArray, h: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The classical Runge-Kutta step of ``x' = A x + B u`` as
    ``x+ = F x + G0 u(t) + Gh u(t + h/2) + G1 u(t + h)``: ``(F, G0, Gh, G1)``.

    Examples
    --------
    >>> import numpy as np
    >>> f, g0, gh, g1 = runge_kutta_maps(np.array([[-1.0]]), np.array([[1.0]]), 0.1)
    >>> bool(abs(f[0, 0] - np.exp(-0.1)) < 1e-7)
    True
    """
    n = a.shape[0]
    ha = h * a
    f = np.eye(n)
    power = np.eye(n)
    for k in range(1, 5):
        power = power @ ha / k
        f = f + power
    # k1 = B u0, k2 = A h/2 k1 + B uh, k3 = A h/2 k2 + B uh, k4 = A h k3 + B u1 (x = 0)
    half = ha / 2
    zero = np.zeros_like(b)
    k1 = (b, zero, zero)
    k2 = (half @ b, b, zero)
    k3 = (half @ half @ b, half @ b + b, zero)
    k4 = (ha @ k3[0], ha @ k3[1], b)
    g0, gh, g1 = (h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(3))
    return f, g0, gh, g1


def midpoint_inputs(u: FloatArray, degree: int = 5) -> FloatArray:
    """``u(t_k + h/2)`` for ``k < T - 1`` from samples ``u`` (T, m): the polynomial of
    ``degree`` through the ``degree + 1`` samples nearest the step (centred inside the episode,
    one-sided at its ends; of a lower degree when the episode has fewer samples), so exact for
    polynomials of that degree.

    Examples
    --------
    >>> import numpy as np
    >>> midpoint_inputs(np.arange(6.0)[:, None] ** 3, degree=3)[:, 0].tolist()
    [0.125, 3.375, 15.625, 42.875, 91.125]
    """
    size = u.shape[0]
    degree = min(degree, size - 1)
    steps = np.arange(size - 1)
    first = np.clip(steps - (degree - 1) // 2, 0, size - 1 - degree)
    offset = steps - first
    mid = np.empty((size - 1, u.shape[1]))
    nodes = np.arange(degree + 1, dtype=np.float64)
    for at in np.unique(offset).tolist():
        x = at + 0.5
        weights = [float(np.prod((x - np.delete(nodes, j)) / (j - np.delete(nodes, j))))
                   for j in range(degree + 1)]  # fmt: skip
        rows = steps[offset == at]
        mid[rows] = sum(w * u[first[rows] + j] for j, w in enumerate(weights))
    return mid


@dataclass(frozen=True)
class _Episodes:
    """The samples of one agent, per episode, and the quantities every evaluation reuses."""

    states: tuple[FloatArray, ...]
    inputs: tuple[FloatArray, ...]
    midpoints: tuple[FloatArray, ...]
    step: float
    cache: dict[tuple[bytes, bytes], Any] = field(default_factory=dict, compare=False)

    @property
    def n(self) -> int:
        return int(self.states[0].shape[1])

    @property
    def m(self) -> int:
        return int(self.inputs[0].shape[1])

    def unpack(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        n = self.n
        return theta[: n * n].reshape(n, n), theta[n * n :].reshape(n, self.m)

    def solved(
        self, theta: FloatArray, weights: FloatArray
    ) -> list[tuple[spl.SuperLU, FloatArray, FloatArray]]:
        """Per episode, for the model ``theta``: the factorised KKT system of the constrained
        least squares (weighted by ``weights`` per state), its states (T, n) - the model's
        trajectory closest to the record - and multipliers (T - 1, n).  The last call's answer
        is kept, for the Jacobian at the same point."""
        key = (theta.tobytes(), weights.tobytes())
        if key in self.cache:
            return self.cache[key]
        f, g0, gh, g1 = runge_kutta_maps(*self.unpack(theta), self.step)
        out = []
        for y, u, mid in zip(self.states, self.inputs, self.midpoints, strict=True):
            size, n = y.shape
            drive = u[:-1] @ g0.T + mid @ gh.T + u[1:] @ g1.T
            shift = sp.eye(size - 1, size, 1, format="csr")
            keep = sp.eye(size - 1, size, format="csr")
            c = sp.kron(shift, sp.eye(n)) - sp.kron(keep, sp.csr_matrix(f))
            w = sp.kron(sp.eye(size), sp.diags(weights))
            lu = spl.splu(sp.bmat([[w, c.T], [c, None]], format="csc"))
            z = lu.solve(np.concatenate([(y * weights).ravel(), drive.ravel()]))
            out.append((lu, z[: size * n].reshape(size, n), z[size * n :].reshape(size - 1, n)))
        self.cache.clear()
        self.cache[key] = out
        return out

    def smoothed(self, theta: FloatArray, weights: FloatArray) -> list[FloatArray]:
        """The model's trajectories closest to the record, one (T, n) array per episode."""
        return [x for _, x, _ in self.solved(theta, weights)]

    def residual(self, theta: FloatArray, weights: FloatArray) -> FloatArray:
        fitted = self.smoothed(theta, weights)
        root = np.sqrt(weights)
        return np.concatenate(
            [((y - x) * root).ravel() for y, x in zip(self.states, fitted, strict=True)]
        )

    def jacobian(self, theta: FloatArray, weights: FloatArray) -> FloatArray:
        """d residual / d theta: the KKT system differentiated, on its factorisation.

        With ``K [x; lam] = [W y; d]`` and ``C`` the steps' constraints, a change of theta
        moves ``C`` by ``dC`` (``-dF`` on each step) and ``d`` by ``dd``, so that
        ``K [dx; dlam] = [-dC^T lam; dd - dC x]``; the maps' derivatives are complex steps
        of :func:`runge_kutta_maps` (exact to rounding)."""
        maps = [_map_derivative(self, theta, j) for j in range(theta.size)]
        root = np.sqrt(weights)
        blocks = []
        for (lu, x, lam), u, mid in zip(
            self.solved(theta, weights), self.inputs, self.midpoints, strict=True
        ):
            size, n = x.shape
            rhs = np.zeros((size * n + (size - 1) * n, theta.size))
            for j, (df, dg0, dgh, dg1) in enumerate(maps):
                top = np.zeros((size, n))
                top[:-1] = lam @ df
                bottom = u[:-1] @ dg0.T + mid @ dgh.T + u[1:] @ dg1.T + x[:-1] @ df.T
                rhs[:, j] = np.concatenate([top.ravel(), bottom.ravel()])
            dx = lu.solve(rhs)[: size * n].reshape(size, n, theta.size)
            blocks.append(-(dx * root[None, :, None]).reshape(size * n, theta.size))
        return np.vstack(blocks)

    def start(self) -> FloatArray:
        """Least squares of Savitzky-Golay derivatives on states and inputs."""
        rates, rows = [], []
        for y, u in zip(self.states, self.inputs, strict=True):
            window = min(101, y.shape[0] - (1 - y.shape[0] % 2))
            if window < 5:
                rates.append(np.gradient(y, self.step, axis=0))
            else:
                rates.append(savgol_filter(y, window, 3, deriv=1, delta=self.step, axis=0))
            rows.append(np.hstack([y, u]))
        gains = np.linalg.lstsq(np.concatenate(rows), np.concatenate(rates), rcond=None)[0].T
        return np.concatenate([gains[:, : self.n].ravel(), gains[:, self.n :].ravel()])


def identify_linear(
    record: Record, agents: int | Sequence[int], *, max_evaluations: int = 200
) -> LinearFit:
    """The maximum-likelihood linear model of ``agents`` from ``record`` (module docstring):
    one agent, or several known to be identical, whose episodes then all enter one fit.

    Parameters
    ----------
    record : Record
        Uniformly sampled episodes of the agent's states and inputs.
    agents : int or sequence of int
        Indices in the record.
    max_evaluations : int
        Of the projected residual, per pass.

    Returns
    -------
    LinearFit

    Raises
    ------
    SpecError
        When an episode is not uniformly sampled.
    """
    step = uniform_step(record)
    group = (agents,) if isinstance(agents, int) else tuple(agents)
    parts = [(p, i) for i in group for p in record.episodes() if p.stop - p.start >= 2]
    inputs = tuple(record.u[p, i] for p, i in parts)
    data = _Episodes(
        tuple(record.x[p, i] for p, i in parts),
        inputs,
        tuple(midpoint_inputs(u, 5) for u in inputs),
        step,
    )
    n, m = data.n, data.m
    unknowns = n * (n + m)
    samples = sum(y.shape[0] for y in data.states)
    if samples - len(parts) <= unknowns:
        message = f"{_named(group)}: {samples} samples in {len(parts)} episodes for {unknowns}"
        nothing = np.full(unknowns, np.nan)
        a, b = data.unpack(nothing)
        square = np.full((unknowns, unknowns), np.nan)
        return LinearFit("too_short", False, message + " unknowns", group, a, b, square,
                         np.full(n, np.nan), float("nan"), 0, discretisation=nothing)  # fmt: skip
    theta, weights, evaluations = data.start(), np.ones(n), 0
    for _ in range(2):
        solver = _solved(data, theta, weights, max_evaluations)
        theta, evaluations = solver.x, evaluations + solver.nfev
        weights = (
            1.0 / np.maximum(_noise(data, theta, weights, unknowns), FLOOR * _spread(data)) ** 2
        )
    coarse = replace(data, midpoints=tuple(midpoint_inputs(u, 3) for u in inputs), cache={})
    other = _solved(coarse, theta, weights, max_evaluations)
    found = _fit(data, group, solver, weights, evaluations + other.nfev, unknowns)
    return replace(found, discretisation=np.asarray(other.x - theta))


def _solved(data: _Episodes, theta: FloatArray, weights: FloatArray, budget: int) -> Any:
    """``scipy.optimize.least_squares`` of the projected residual from ``theta``."""
    return least_squares(
        data.residual,
        theta,
        jac=data.jacobian,
        args=(weights,),
        x_scale="jac",
        method="trf",
        xtol=1e-12,
        ftol=1e-14,
        gtol=1e-12,
        max_nfev=budget,
    )


def _map_derivative(
    data: _Episodes, theta: FloatArray, j: int
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """d(F, G0, Gh, G1) / d theta_j by a complex step of :func:`runge_kutta_maps`."""
    moved = theta.astype(complex)
    moved[j] += 1e-30j
    a, b = data.unpack(moved)
    df, dg0, dgh, dg1 = (np.imag(m) / 1e-30 for m in runge_kutta_maps(a, b, data.step))
    return df, dg0, dgh, dg1


def _spread(data: _Episodes) -> FloatArray:
    """Each state's standard deviation over the record (at least the smallest float)."""
    return np.asarray(np.maximum(np.concatenate(data.states).std(axis=0), np.finfo(float).tiny))


def _noise(data: _Episodes, theta: FloatArray, weights: FloatArray, unknowns: int) -> FloatArray:
    """Each state's noise from the residuals, with the fit's degrees of freedom."""
    fitted = data.smoothed(theta, weights)
    squares = sum(((y - x) ** 2).sum(axis=0) for y, x in zip(data.states, fitted, strict=True))
    samples = sum(y.shape[0] for y in data.states)
    dof = samples - unknowns / data.n - len(data.states)
    return np.sqrt(np.asarray(squares) / max(dof, 1.0))


def _fit(
    data: _Episodes,
    group: tuple[int, ...],
    solver: Any,
    weights: FloatArray,
    evaluations: int,
    unknowns: int,
) -> LinearFit:
    """The fit of the last pass: its noise, covariance, residuals' correlation, excitation and
    status."""
    theta = np.asarray(solver.x)
    noise = _noise(data, theta, weights, unknowns)
    correlations = _autocorrelations(data, data.smoothed(theta, weights))
    correlated = correlations > CORRELATED
    relative = noise / _spread(data)
    systematic = float(relative[correlated].max()) if correlated.any() else 0.0
    jac = np.asarray(solver.jac)
    scaled = jac / np.maximum(np.linalg.norm(jac, axis=0), np.finfo(float).tiny)
    values = np.linalg.svd(scaled, compute_uv=False)
    excitation = float(values.min() / values.max())
    covariance = float(np.mean(noise**2 * weights)) * np.linalg.pinv(jac.T @ jac)
    name = _named(group)
    if int(solver.status) <= 0:
        status, message = "not_converged", f"{name}: {solver.message}"
    elif excitation < EXCITED:
        status = "not_excited"
        message = (
            f"{name}: the record does not tell the model's entries apart (the scaled "
            f"Jacobian's singular values span {excitation:.1e} < {EXCITED:g}): its inputs are, "
            "or nearly are, a feedback of its states; record it with probing inputs"
        )
    elif systematic > RESOLVED:
        status = "model_inadequate"
        message = (
            f"{name}: the residuals of the linear fit are correlated (lag-one autocorrelation "
            f"{correlations.max():.2f} > {CORRELATED}) and {systematic:.1e} of the state's "
            f"spread (> {RESOLVED:g}): the agent is not linear and time-invariant, "
            "its inputs change too fast for the sampling, or they were not recorded exactly; "
            "use --algorithm off-policy"
        )
    else:
        status = "identified"
        message = f"{name}: identified in {evaluations} evaluations, noise {_listed(noise)}"
    a, b = data.unpack(theta)
    return LinearFit(
        status,
        status == "identified",
        message,
        group,
        a,
        b,
        covariance,
        noise,
        float(correlations.max()),
        evaluations,
        excitation,
        systematic,
    )


def _autocorrelations(data: _Episodes, fitted: Sequence[FloatArray]) -> FloatArray:
    """Each state's lag-one autocorrelation of its residuals within the episodes."""
    lagged = np.zeros(data.n)
    power = np.zeros(data.n)
    for y, x in zip(data.states, fitted, strict=True):
        e = y - x
        lagged += (e[1:] * e[:-1]).sum(axis=0)
        power += (e**2).sum(axis=0)
    return np.asarray(lagged / np.maximum(power, np.finfo(float).tiny))


def _named(group: Sequence[int]) -> str:
    """``agent 2`` or ``agents 1, 2, 3`` (numbered from 1)."""
    numbers = ", ".join(str(i + 1) for i in group)
    return f"agent {numbers}" if len(group) == 1 else f"agents {numbers}"


def _listed(values: FloatArray) -> str:
    return "(" + ", ".join(f"{v:.3g}" for v in values) + ")"
