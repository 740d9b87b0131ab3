"""One agent's interval equations on a record: the regression that off-policy learning and
on-policy evaluation solve (the equation is derived in
:mod:`optcoord.optimal.from_data.off_policy`).

:class:`RecordRegression` holds agent i's basis ``Phi_i`` at every sample, its policy features
``psi_i``, the intervals and the running cost (22), and solves the equations of a joint
target policy in two ways:

- :meth:`RecordRegression.evaluate`, for a noise-free record: least squares on disjoint
  intervals, with the rank, condition and residual diagnostics;
- :meth:`RecordRegression.evaluate_noisy`, for a smoothed noisy record
  (:class:`NoisePlan`): overlapping intervals, means corrected and the normal matrix
  bias-compensated (:mod:`optcoord.optimal.from_data.errors_in_variables`).

Either keeps the last equations, from which :meth:`RecordRegression.error_estimate` gives the
jackknife bound on the relative error of ``theta_i``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy
from numpy.typing import NDArray
from scipy.integrate import simpson, trapezoid

from optcoord.errors import DimensionError
from optcoord.model.records import Record
from optcoord.optimal.bases import Basis
from optcoord.optimal.from_data.errors_in_variables import (
    BLOCKS,
    corrected,
    jackknife,
    jackknife_spread,
    lag_matrix,
    relative_error,
    reweighted,
    row_covariances,
)
from optcoord.optimal.ocp import OptimalControlProblem
from optcoord.optimal.quadrature import integrals_between

__all__ = ["NoisePlan", "RecordRegression", "diagnostics"]

FloatArray = NDArray[np.float64]
Policy = Callable[[FloatArray], FloatArray]

CHUNK = 64
"""Rows whose noise covariance is computed at once (memory: CHUNK x interval x P x S)."""


@dataclass(frozen=True)
class NoisePlan:
    """How a smoothed noisy record is regressed.

    Attributes
    ----------
    variance : (S,) ndarray
        The raw noise variance of each stacked-state column.
    variance_factor : float
        ``sum h^2`` of the smoother: the variance left at a sample is ``variance * factor``.
    autocorrelation : (2 W - 1,) ndarray
        The smoother's ``sum_k h_k h_{k+d}``.
    interval : int
        Steps per interval (even for Simpson).
    shift : int
        Steps between the starts of consecutive (overlapping) intervals.
    """

    variance: FloatArray
    variance_factor: float
    autocorrelation: FloatArray
    interval: int
    shift: int

    def starts(self, parts: Sequence[slice]) -> NDArray[np.intp]:
        """The first sample of every interval, within each of the episodes ``parts``."""
        out = [np.arange(p.start, p.stop - self.interval, self.shift) for p in parts]
        return np.concatenate(out).astype(np.intp)


class RecordRegression:
    """Agent i's terms on a record (module docstring)."""

    def __init__(
        self,
        i: int,
        ocp: OptimalControlProblem,
        basis: Basis,
        record: Record,
        states: FloatArray,
        edges: tuple[NDArray[np.intp], NDArray[np.intp]],
        settings: Any,
        multipliers: tuple[sympy.Expr, ...],
    ) -> None:
        self.i, self.ocp, self.rule = i, ocp, settings.quadrature
        self.t, self.edges, self.parts = record.t, edges, record.episodes()
        n, moving = ocp.n_states, ocp.moving
        symbols = basis.symbols()
        leader = {  # a static leader is a constant; a moving one is read from the record
            sym: float(ocp.leader[k])
            for sym, (_, a, k) in zip(symbols, basis.variables, strict=True)
            if a < 0 and not moving
        }
        kept = [
            (sym, a, k)
            for sym, (_, a, k) in zip(symbols, basis.variables, strict=True)
            if a >= 0 or moving
        ]
        own = [sym for sym, _, _ in kept]
        self.columns = [(a if a >= 0 else ocp.n_agents) * n + k for _, a, k in kept]
        self.group = sorted({a for _, a, _ in basis.variables if a >= 0})
        if ocp.shared_state:  # every player's input moves the shared state
            self.group = list(range(ocp.n_agents))
        exprs = [e.subs(leader) for e in basis.expressions]
        self.own, self.expressions = own, exprs  # the basis's state symbols, Phi_i in them
        self._phi = sympy.lambdify(own, exprs, "numpy")
        self.symbolic = _features(exprs, own)
        stray = {str(v) for h in multipliers for v in h.free_symbols} - {str(v) for v in own}
        if stray:
            raise DimensionError(
                f"multipliers: {sorted(stray)[0]} is not a state of agent {i}'s basis "
                f"(its symbols: {', '.join(str(v) for v in own)})"
            )
        self.symbolic += [sympy.expand(f * h) for h in multipliers for f in self.symbolic]
        self._psi = sympy.lambdify(own, self.symbolic, "numpy")
        self.states = states
        self.phi = self.phi_at(states)
        self.features = self.psi_at(states)
        self.last: dict[str, Any] = {}  # the last equations solved (for the error estimate)
        self._phi_corrected: tuple[FloatArray, FloatArray] | None = None

    def phi_at(self, states: FloatArray) -> FloatArray:
        """``Phi_i`` at stacked states (T, S) -> (T, P)."""
        local = states[:, self.columns]
        return _columns(self._phi(*local.T), local.shape[0])

    def psi_at(self, states: FloatArray) -> FloatArray:
        """``psi_i`` at stacked states (T, S) -> (T, len(psi_i))."""
        local = states[:, self.columns]
        return _columns(self._psi(*local.T), local.shape[0])

    def policy(self, w_own: FloatArray) -> Policy:
        """The improved policy ``mu_i = -1/2 R_i^{-1} W_ii psi_i`` as a function of X."""
        gain = -0.5 * np.linalg.solve(self.ocp.r[self.i], w_own)
        return lambda states: np.asarray(self.psi_at(states) @ gain.T, dtype=np.float64)

    def running_cost(self, u: FloatArray) -> FloatArray:
        """``r_i`` at every sample with the joint inputs ``u`` (T, N, m)."""
        inputs = [u[:, j] for j in range(u.shape[1])]
        return self.ocp.running_cost_samples(self.i, self.states, u[:, self.i], inputs)

    def evaluate(
        self, mu: FloatArray, u: FloatArray, s: Any
    ) -> tuple[tuple[FloatArray, FloatArray] | None, dict[str, Any]]:
        """Solve agent i's interval equations under the joint target policy ``mu`` (T, N, m)."""
        start, end = self.edges
        integrand = [np.einsum("tm,tp->tmp", u[:, k] - mu[:, k], self.features) for k in self.group]
        cost = self.running_cost(mu)
        rows = [self.phi[end] - self.phi[start]]
        for block in integrand:
            flat = block.reshape(block.shape[0], -1)
            rows.append(-integrals_between(self.t, flat, start, end, self.rule))
        a = np.hstack(rows)
        b = -integrals_between(self.t, cost[:, None], start, end, self.rule)[:, 0]
        diag = diagnostics(self.i, a, s.rank_tolerance)
        if diag["rank"] < a.shape[1]:
            diag["residual"] = float("nan")
            return None, diag
        w: FloatArray = np.asarray(np.linalg.lstsq(a, b, rcond=None)[0], dtype=np.float64)
        scale = max(float(np.linalg.norm(b)), 1e-300)
        diag["residual"] = float(np.linalg.norm(a @ w - b)) / scale
        self.last = {"a": a, "b": b, "w": w}
        return self._split(w, mu.shape[2]), diag

    def evaluate_noisy(
        self, policies: Sequence[Policy], u: FloatArray, s: Any, plan: NoisePlan
    ) -> tuple[tuple[FloatArray, FloatArray] | None, dict[str, Any]]:
        """Solve agent i's equations on the smoothed noisy record, corrected for the noise of
        ``plan`` (module docstring)."""
        smoothed = plan.variance * plan.variance_factor
        if self._phi_corrected is None:  # the basis does not depend on the policy
            self._phi_corrected = corrected(self.phi_at, self.states, smoothed)
        phi, phi_jac = self._phi_corrected

        def sample_terms(states: FloatArray) -> FloatArray:
            mu = [np.asarray(p(states), dtype=np.float64) for p in policies]
            psi = self.psi_at(states)
            terms = [((u[:, k] - mu[k])[:, :, None] * psi[:, None, :]) for k in self.group]
            flat = [t.reshape(t.shape[0], -1) for t in terms]
            cost = self.ocp.running_cost_samples(self.i, states, mu[self.i], mu)
            return np.hstack([*flat, cost[:, None]])

        terms, terms_jac = corrected(sample_terms, self.states, smoothed)
        starts = plan.starts(self.parts)
        weights = _weights(self.t[starts[0] : starts[0] + plan.interval + 1], self.rule)
        rows = starts[:, None] + np.arange(plan.interval + 1)[None, :]
        ends = starts + plan.interval
        augmented = np.hstack(
            [phi[ends] - phi[starts], -np.einsum("m,kmp->kp", weights, terms[rows])]
        )
        a, b = augmented[:, :-1], augmented[:, -1]
        diag = diagnostics(self.i, a, s.rank_tolerance)
        lags = lag_matrix(plan.autocorrelation, weights.size)  # once for all rows
        covariances = np.concatenate(
            [
                row_covariances(
                    _sensitivity(part, rows, starts, ends, phi_jac, terms_jac, weights),
                    lags,
                    plan.variance,
                )
                for part in np.array_split(np.arange(starts.size), max(1, starts.size // CHUNK))
            ]
        )
        w, blocks = reweighted(augmented, covariances)
        if diag["rank"] < a.shape[1] or w is None:
            diag["residual"] = float("nan")
            diag["noise_covers_excitation"] = w is None
            return None, diag
        diag["residual"] = float(np.linalg.norm(a @ w - b)) / max(float(np.linalg.norm(b)), 1e-300)
        self.last.update(blocks=blocks, w=w)
        return self._split(w, u.shape[2]), diag

    def error_estimate(self) -> float:
        """The jackknife bound ``3 max sd(theta_i) / max |theta_i|`` of the last equations."""
        size = self.phi.shape[1]
        if "blocks" in self.last:
            sd = jackknife(self.last["blocks"])
        elif "a" in self.last:
            sd = _jackknife_rows(self.last["a"], self.last["b"])
        else:
            return float("inf")
        theta = self.last["w"][:size]
        return relative_error(theta, None if sd is None else sd[:size])

    def _split(self, w: FloatArray, m: int) -> tuple[FloatArray, FloatArray]:
        """``theta_i`` and ``W_ii`` from the stacked unknowns."""
        size, width = self.phi.shape[1], self.features.shape[1]
        own = self.group.index(self.i)
        w_own = w[size + own * m * width : size + (own + 1) * m * width]
        return w[:size], np.asarray(w_own.reshape(m, width), dtype=np.float64)


def _jackknife_rows(a: FloatArray, b: FloatArray) -> FloatArray:
    """The delete-one-block jackknife's standard deviations of ``lstsq(a, b)`` (noise-free
    records: least squares on the rows kept, not normal equations, whose conditioning is the
    square of theirs)."""
    parts = np.array_split(np.arange(a.shape[0]), BLOCKS)
    solved = []
    for part in parts:
        keep = np.ones(a.shape[0], dtype=bool)
        keep[part] = False
        solved.append(
            np.asarray(np.linalg.lstsq(a[keep], b[keep], rcond=None)[0], dtype=np.float64)
        )
    return jackknife_spread(solved)


def diagnostics(i: int, a: FloatArray, rank_tolerance: float) -> dict[str, Any]:
    """Rank, unknowns, intervals, condition and informative share of a regression."""
    sv = np.linalg.svd(a, compute_uv=False)
    rank = int(np.sum(sv > rank_tolerance * sv[0])) if sv.size and sv[0] > 0 else 0
    norms = np.linalg.norm(a, axis=1)
    return {
        "agent": i,
        "rank": rank,
        "unknowns": a.shape[1],
        "intervals": a.shape[0],
        "condition": float(sv[0] / sv[-1]) if sv.size and sv[-1] > 0 else float("inf"),
        "informative_share": float(np.mean(norms > 1e-12 * norms.max())) if norms.size else 0.0,
    }


def _sensitivity(
    part: NDArray[np.intp],
    rows: NDArray[np.intp],
    starts: NDArray[np.intp],
    ends: NDArray[np.intp],
    phi_jac: FloatArray,
    terms_jac: FloatArray,
    weights: FloatArray,
) -> FloatArray:
    """Derivatives (K, L + 1, P, S) of rows ``part`` with respect to the smoothed states at
    their samples: the basis at the two ends, the quadrature of the integrands inside."""
    size = phi_jac.shape[1]
    sens = np.zeros((part.size, weights.size, size + terms_jac.shape[1], phi_jac.shape[2]))
    sens[:, -1, :size] += phi_jac[ends[part]]
    sens[:, 0, :size] -= phi_jac[starts[part]]
    sens[:, :, size:] = -weights[None, :, None, None] * terms_jac[rows[part]]
    return sens


def _weights(t: FloatArray, rule: str) -> FloatArray:
    """The quadrature weights of one interval's samples ``t``."""
    integrate = trapezoid if rule == "trapezoid" else simpson
    return np.asarray(integrate(np.eye(t.size), x=t, axis=0), dtype=np.float64)


def _columns(value: Any, size: int) -> FloatArray:
    """lambdify's list output as a (T, P) array (constants broadcast)."""
    return np.stack(
        [np.broadcast_to(np.asarray(v, dtype=np.float64), (size,)) for v in value], axis=1
    )


def _features(exprs: Sequence[sympy.Expr], symbols: Sequence[sympy.Symbol]) -> list[sympy.Expr]:
    """psi: the distinct monomials of the basis's derivatives (polynomial bases), else the
    distinct nonzero derivatives themselves."""
    derivatives = [sympy.expand(sympy.diff(e, v)) for e in exprs for v in symbols]
    derivatives = [d for d in derivatives if d != 0]
    if all(d.is_polynomial(*symbols) for d in derivatives):
        monoms = sorted(
            {mono for d in derivatives for mono in sympy.Poly(d, *symbols).monoms()}, reverse=True
        )
        return [sympy.Mul(*(v**p for v, p in zip(symbols, mono, strict=True))) for mono in monoms]
    out: list[sympy.Expr] = []
    for d in derivatives:
        if not any(sympy.simplify(d - o) == 0 for o in out):
            out.append(d)
    return out
