"""Off-policy, model-free multiagent policy iteration from one recorded batch.

In the style of Jiang & Jiang (Automatica 2012) and its nonlinear-affine extension (Bian,
Jiang & Jiang 2014), carried to the multiagent cost (22).  The record was made under any
exploring behaviour inputs u; agent i evaluates the joint target policy mu^l and improves its
own, from the record alone: neither f nor g is used.

Along the record, with ``V_i = Phi_i^T theta_i`` over the states of i and its neighbours
(agents ``k`` in ``G_i = {i} u N_i``), ``x_k' = f_k + g_k mu_k + g_k (u_k - mu_k)`` and the
policy-evaluation equation ``grad V_i^T (f + g mu) = -r_i(x, mu_i)`` give, over each interval
``[t_a, t_b]``::

    theta_i^T (Phi_i(x_b) - Phi_i(x_a)) - sum_{k in G_i} int (u_k - mu_k)^T W_ik psi_i dt
        = -int r_i(x, mu_i) dt

with the unknown ``g_k^T dV_i/dx_k = W_ik psi_i(x)``: ``psi_i`` are the distinct monomials of
the basis's derivatives (for a polynomial basis; the derivatives themselves otherwise), exact
when g is constant.  Each iteration solves one least-squares problem per agent on the same
record, then sets every ``mu_i^{l+1} = -1/2 R_i^{-1} W_ii psi_i`` (report (30)/(39)), until
``max_i ||theta_i^{l+1} - theta_i^l||^2 <= epsilon``.

Excitation is diagnosed per agent and iteration: the rank of the regression against its
unknowns, its condition number, and the share of intervals that carry information (rows of
norm above 1e-12 of the largest).  A rank below the unknowns is ``excitation_lost`` with those
numbers.  Statuses (:data:`STATUSES`): ``converged``, ``max_iterations``, ``excitation_lost``,
``evaluation_inaccurate`` (the weights stopped but the last regression's relative residual is
above ``evaluation_tolerance``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import casadi as ca
import numpy as np
import sympy
from numpy.typing import NDArray

from optcoord.errors import DimensionError
from optcoord.model.records import Record
from optcoord.optimal.bases import Basis
from optcoord.optimal.ocp import OptimalControlProblem
from optcoord.optimal.quadrature import QUADRATURES, integrals_between
from optcoord.results import Result

__all__ = [
    "STATUSES",
    "OffPolicyResult",
    "OffPolicySettings",
    "RecordRegression",
    "interval_edges",
    "numeric_policy",
    "off_policy_iteration",
]

FloatArray = NDArray[np.float64]
Policy = Callable[[FloatArray], FloatArray]
"""A joint policy of one agent: stacked states (T, N n) -> inputs (T, m)."""

STATUSES = ("converged", "max_iterations", "excitation_lost", "evaluation_inaccurate")
"""Statuses of :class:`OffPolicyResult`; only ``converged`` is a success."""


@dataclass(frozen=True)
class OffPolicySettings:
    """Settings of :func:`off_policy_iteration`.

    Attributes
    ----------
    samples_per_interval : int
        Record steps per integration interval; even for ``simpson`` (its fourth order holds on
        an even number of steps: an odd one is refused).
    quadrature : {"simpson", "trapezoid"}
        ``simpson`` by default: on the noise-free records of the docs (2-10 ms sampling, 10
        steps per interval) its bias is below 1e-5 relative, the trapezoid's about 1e-2.
    epsilon : float
        Stop when ``max_i ||theta_i^{l+1} - theta_i^l||^2 <= epsilon``.
    max_iterations : int
    evaluation_tolerance : float
        Largest relative residual ``|A w - b| / |b|`` of the interval equations of a
        ``converged`` evaluation (``--tolerance``); above it the status is
        ``evaluation_inaccurate``.
    rank_tolerance : float
        Singular values below this fraction of the largest count as zero.
    """

    samples_per_interval: int = 10
    quadrature: str = "simpson"
    epsilon: float = 1e-12
    max_iterations: int = 30
    evaluation_tolerance: float = 1e-3
    rank_tolerance: float = 1e-10

    def __post_init__(self) -> None:
        if self.samples_per_interval < 1:
            raise ValueError(
                f"samples_per_interval: expected >= 1, got {self.samples_per_interval}"
            )
        if self.quadrature not in QUADRATURES:
            raise ValueError(f"quadrature: expected one of {', '.join(QUADRATURES)}")
        if self.quadrature == "simpson" and self.samples_per_interval % 2:
            raise ValueError(
                f"samples_per_interval: simpson needs an even number of steps per interval, got "
                f"{self.samples_per_interval} (give an even count, or the trapezoid rule)"
            )
        if not (0 < self.evaluation_tolerance < 1):
            raise ValueError(
                "evaluation_tolerance: expected a number in (0, 1), got "
                f"{self.evaluation_tolerance}"
            )
        if not (self.epsilon > 0 and self.max_iterations >= 1):
            raise ValueError("epsilon > 0 and max_iterations >= 1 are needed")


@dataclass(frozen=True)
class OffPolicyResult(Result):
    """Learned weights with their diagnostics.

    Attributes
    ----------
    status, success, message
    theta : tuple of (P_i,) ndarray
        Value weights per agent, in the order of each basis.
    policy_weights : tuple of (m_i, len(psi_i)) ndarray
        ``W_ii``: ``mu_i = -1/2 R_i^{-1} W_ii psi_i(x)``.
    features : tuple of list of sympy.Expr
        ``psi_i`` per agent, in the basis's symbols.
    history : tuple of dict
        Per iteration: ``change`` and per agent ``rank``, ``unknowns``, ``condition``,
        ``informative_share``, ``residual``.
    iterations : int
    """

    STATUSES: ClassVar[tuple[str, ...]] = STATUSES
    SUCCESSES: ClassVar[frozenset[str] | None] = frozenset({"converged"})

    theta: tuple[FloatArray, ...]
    policy_weights: tuple[FloatArray, ...]
    features: tuple[list[sympy.Expr], ...]
    history: tuple[dict[str, Any], ...]
    iterations: int
    bases: tuple[Basis, ...] = field(default=())


def off_policy_iteration(
    record: Record,
    ocp: OptimalControlProblem,
    bases: Sequence[Basis],
    initial: Sequence[Policy],
    settings: OffPolicySettings | None = None,
    *,
    multipliers: Sequence[Sequence[sympy.Expr]] = (),
) -> OffPolicyResult:
    """Learn V_i and mu_i of every agent from ``record`` (module docstring).

    Parameters
    ----------
    record : Record
        Made under any exploring inputs; checked against the network's agents and sizes.
    ocp : NetworkOCP
        Only its topology, costs (22) and static leader are read - never f or g.
    bases : sequence of Basis
        One value basis per agent (:func:`optcoord.optimal.bases.make_basis`).
    initial : sequence of callables
        The initial target policy of each agent on stacked states (T, N n) -> (T, m_i); it
        should be admissible (the learner cannot check that without a model).
    multipliers : sequence of sequences of sympy.Expr, optional
        Per agent (or empty for none), functions h(x) in its basis's symbols
        (``sympy.Symbol("x0_0", real=True)``, ...) for an input matrix g that depends on the
        state: psi_i then also holds every monomial times every h, so ``g^T dV/dx`` is
        representable (the converse-HJB agent's ``g = (0, cos(2 x1) + 2)`` needs
        ``cos(2 x1)``).  Expressions, never strings: nothing is parsed or evaluated here.
    """
    # Long on purpose: the iteration reads as the algorithm - evaluate every agent on the same
    # intervals, diagnose, improve all at once, stop.
    s = settings or OffPolicySettings()
    n_agents = ocp.n_agents
    m = ocp.input_sizes[0]
    states, inputs = ocp.record_samples(record, s.samples_per_interval + 1)
    edges = interval_edges(record, s.samples_per_interval)
    if edges[0].size == 0:
        raise DimensionError("record: no interval of samples_per_interval samples")
    if multipliers and len(multipliers) != n_agents:
        raise DimensionError(f"multipliers: expected one sequence per agent ({n_agents})")
    extra = [tuple(multipliers[i]) if multipliers else () for i in range(n_agents)]
    pieces = [
        RecordRegression(i, ocp, bases[i], record, states, edges, s, extra[i])
        for i in range(n_agents)
    ]
    mu = np.stack(
        [np.asarray(initial[i](states), dtype=np.float64) for i in range(n_agents)], axis=1
    )
    theta = [np.zeros(b.size) for b in bases]
    weights: list[FloatArray] = [np.zeros((m, p.features.shape[1])) for p in pieces]
    history: list[dict[str, Any]] = []
    status, message = "max_iterations", ""
    for iteration in range(1, s.max_iterations + 1):
        diagnostics = []
        new_theta = []
        for i, piece in enumerate(pieces):
            solved, diag = piece.evaluate(mu, inputs, s)
            diagnostics.append(diag)
            if solved is None:
                history.append({"iteration": iteration, "change": None, "agents": diagnostics})
                return OffPolicyResult(
                    "excitation_lost",
                    False,
                    f"excitation lost at iteration {iteration}, agent {i}: rank {diag['rank']} "
                    f"of {diag['unknowns']} unknowns (condition {diag['condition']:.3g}, "
                    f"{100 * diag['informative_share']:.0f}% of the intervals informative)",
                    tuple(theta),
                    tuple(weights),
                    tuple(p.symbolic for p in pieces),
                    tuple(history),
                    iteration,
                    tuple(bases),
                )
            new_theta.append(solved[0])
            weights[i] = solved[1]
        change = max(float(np.sum((a - b) ** 2)) for a, b in zip(new_theta, theta, strict=True))
        theta = new_theta
        history.append(
            {
                "iteration": iteration,
                "change": change,
                "theta": [t.tolist() for t in theta],
                "agents": diagnostics,
            }
        )
        mu = np.stack([piece.improved(weights[i]) for i, piece in enumerate(pieces)], axis=1)
        if iteration > 1 and change <= s.epsilon:
            worst = max(d["residual"] for d in diagnostics)
            if worst > s.evaluation_tolerance:
                status = "evaluation_inaccurate"
                message = (
                    f"the weights stopped at iteration {iteration}, but the evaluation residual "
                    f"is {worst:.3g} > {s.evaluation_tolerance:g}: the basis or the integrals "
                    "cannot represent V_i"
                )
            else:
                status = "converged"
                message = f"converged in {iteration} iterations (change {change:.3g})"
            break
    else:
        message = f"no convergence in {s.max_iterations} iterations (change {change:.3g})"
    return OffPolicyResult(
        status,
        status == "converged",
        message,
        tuple(theta),
        tuple(weights),
        tuple(p.symbolic for p in pieces),
        tuple(history),
        len(history),
        tuple(bases),
    )


def interval_edges(record: Record, per: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Start and end sample indices of the record's intervals of ``per`` steps, each within
    one episode (a trailing part shorter than ``per`` is not used)."""
    starts, ends = [], []
    for part in record.episodes():
        first = np.arange(part.start, part.stop - per, per)
        starts.append(first)
        ends.append(first + per)
    return np.concatenate(starts).astype(np.intp), np.concatenate(ends).astype(np.intp)


class RecordRegression:
    """One agent's terms on a record: the basis at every sample (``phi``), the policy
    features ``psi_i`` (``features``, ``symbolic``), the interval ends, and the running cost
    (22); shared by the off-policy iteration and the on-policy evaluation
    (:mod:`optcoord.optimal.from_data.record_evaluation`)."""

    def __init__(
        self,
        i: int,
        ocp: OptimalControlProblem,
        basis: Basis,
        record: Record,
        states: FloatArray,
        edges: tuple[NDArray[np.intp], NDArray[np.intp]],
        settings: OffPolicySettings,
        multipliers: tuple[sympy.Expr, ...],
    ) -> None:
        self.i, self.ocp, self.rule = i, ocp, settings.quadrature
        self.t, self.edges = record.t, edges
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
        columns = [(a if a >= 0 else ocp.n_agents) * n + k for _, a, k in kept]
        self.group = sorted({a for _, a, _ in basis.variables if a >= 0})
        if ocp.shared_state:  # every player's input moves the shared state
            self.group = list(range(ocp.n_agents))
        exprs = [e.subs(leader) for e in basis.expressions]
        self.own, self.expressions = own, exprs  # the basis's state symbols, Phi_i in them
        phi = sympy.lambdify(own, exprs, "numpy")
        local = states[:, columns]
        self.phi = _columns(phi(*local.T), local.shape[0])
        self.symbolic = _features(exprs, own)
        stray = {str(v) for h in multipliers for v in h.free_symbols} - {str(v) for v in own}
        if stray:
            raise DimensionError(
                f"multipliers: {sorted(stray)[0]} is not a state of agent {i}'s basis "
                f"(its symbols: {', '.join(str(v) for v in own)})"
            )
        self.symbolic += [sympy.expand(f * h) for h in multipliers for f in self.symbolic]
        psi = sympy.lambdify(own, self.symbolic, "numpy")
        self.features = _columns(psi(*local.T), local.shape[0])
        self.states = states

    def evaluate(
        self, mu: FloatArray, u: FloatArray, s: OffPolicySettings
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
        sv = np.linalg.svd(a, compute_uv=False)
        rank = int(np.sum(sv > s.rank_tolerance * sv[0])) if sv.size and sv[0] > 0 else 0
        norms = np.linalg.norm(a, axis=1)
        diag: dict[str, Any] = {
            "agent": self.i,
            "rank": rank,
            "unknowns": a.shape[1],
            "intervals": a.shape[0],
            "condition": float(sv[0] / sv[-1]) if sv.size and sv[-1] > 0 else float("inf"),
            "informative_share": float(np.mean(norms > 1e-12 * norms.max())) if norms.size else 0.0,
        }
        if rank < a.shape[1]:
            diag["residual"] = float("nan")
            return None, diag
        w: FloatArray = np.asarray(np.linalg.lstsq(a, b, rcond=None)[0], dtype=np.float64)
        scale = max(float(np.linalg.norm(b)), 1e-300)
        diag["residual"] = float(np.linalg.norm(a @ w - b)) / scale
        size = self.phi.shape[1]
        width = self.features.shape[1]
        m = mu.shape[2]
        own_block = self.group.index(self.i)
        w_own = w[size + own_block * m * width : size + (own_block + 1) * m * width]
        return (w[:size], np.asarray(w_own.reshape(m, width), dtype=np.float64)), diag

    def improved(self, w_own: FloatArray) -> FloatArray:
        """``mu_i = -1/2 R_i^{-1} W_ii psi_i`` at every sample, (T, m)."""
        gain = -0.5 * np.linalg.solve(self.ocp.r[self.i], w_own)
        return np.asarray(self.features @ gain.T, dtype=np.float64)

    def running_cost(self, u: FloatArray) -> FloatArray:
        """``r_i`` at every sample with the joint inputs ``u`` (T, N, m)."""
        inputs = [u[:, j] for j in range(u.shape[1])]
        return self.ocp.running_cost_samples(self.i, self.states, u[:, self.i], inputs)


def numeric_policy(policy: ca.Function) -> Policy:
    """A CasADi policy of X as a function of stacked states (T, size) -> (T, m)."""

    def call(states: FloatArray) -> FloatArray:
        out = policy.map(states.shape[0])(states.T)
        return np.asarray(out, dtype=np.float64).T.reshape(states.shape[0], -1)

    return call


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
