"""Cooperative Q-learning (report Sec. 5.2) for discrete-time agents.

Agents ``x_i(k+1) = x_i(k) + T (f_i(x_i) + g_i(x_i) u_i(k))`` (the Euler step of the
continuous model; report 5.2.3 is exactly this for single integrators) with the per-step costs
of (22), discounted by gamma.  Agent i approximates ``Q_i(xbar_i, u_i) = phi_i^T theta_i`` and
acts by the minimiser of the Q-function actually used (the report's README: the stated
controls of 5.2.3 do not follow from its Q-function).

Q bases (:data:`Q_BASES`):

* ``report``: the one-parameter ``(x_j - x_i)^2 + (x_j - x_i) u_i + u_i^2`` of 5.2.3 (summed over
  neighbours).  Its minimiser is ``u_i = -(x_j - x_i) / 2`` whatever theta is - it moves agents
  *apart* - which the runs report as it is;
* ``quadratic``: every degree-2 monomial in the differences ``x_i - x_j`` (and ``x_i - x_0``) and
  u_i, so that the LQ Q-function is representable.

Algorithms:

* :func:`q_policy_iteration` - the two steps of 5.2.2 with the projection P as batch least
  squares on the Bellman equation of the current policy (LSTD-Q), then u = argmin Q;
* :func:`td_q_learning` - steps 1-8: the temporal-difference rule (41) with the parametric Q,
  online along one trajectory, with a step size and exploration noise.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import casadi as ca
import numpy as np
import sympy
from numpy.typing import NDArray

from optcoord.errors import DimensionError
from optcoord.model.agents import DiscreteAgentModel
from optcoord.optimal.bases import _to_casadi
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.results import Result

__all__ = [
    "Q_BASES",
    "Q_STATUSES",
    "QBasis",
    "QResult",
    "make_q_basis",
    "q_bellman_function",
    "q_policy_iteration",
    "td_q_learning",
]

Q_STATUSES = ("converged", "max_iterations", "diverged", "completed")
"""Statuses of :class:`QResult`: batch Q-policy iteration ends ``converged`` or
``max_iterations``; the TD rule ``completed`` or ``diverged``."""

FloatArray = NDArray[np.float64]
Q_BASES = ("report", "quadratic")


@dataclass(frozen=True)
class QBasis:
    """A Q-function basis of one agent over (differences, u_i)."""

    agent: int
    expressions: tuple[sympy.Expr, ...]
    state_symbols: tuple[tuple[sympy.Symbol, int, int], ...]  # (symbol, agent (-1 leader), k)
    input_symbols: tuple[sympy.Symbol, ...]
    name: str

    @property
    def size(self) -> int:
        return len(self.expressions)

    def strings(self) -> list[str]:
        return [sympy.sstr(e) for e in self.expressions]


def make_q_basis(name: str, ocp: NetworkOCP, agent: int) -> QBasis:
    """The named Q basis of ``agent`` over its neighbourhood in ``ocp``."""
    if name not in Q_BASES:
        raise ValueError(f"q basis: unknown {name!r}; known: {', '.join(Q_BASES)}")
    n, m = ocp.n_states, ocp.agents[agent].n_inputs
    members = [agent, *ocp.neighbours(agent)]
    states = [(sympy.Symbol(f"x{a}_{k}", real=True), a, k) for a in members for k in range(n)]
    if ocp.pinning[agent] > 0:
        states += [(sympy.Symbol(f"l_{k}", real=True), -1, k) for k in range(n)]
    table = {(a, k): s for s, a, k in states}
    us = tuple(sympy.Symbol(f"u{agent}_{k}", real=True) for k in range(m))
    diffs = [table[(agent, k)] - table[(j, k)] for j in ocp.neighbours(agent) for k in range(n)]
    if ocp.pinning[agent] > 0:
        diffs += [table[(agent, k)] - table[(-1, k)] for k in range(n)]
    if name == "report":
        if n != 1 or m != 1:
            raise DimensionError("q basis 'report' is the scalar one-parameter form of 5.2.3")
        node = sum((-d) ** 2 + (-d) * us[0] + us[0] ** 2 for d in diffs)
        expressions: list[sympy.Expr] = [node]
    else:
        expressions = [
            sympy.Mul(*c) for c in itertools.combinations_with_replacement([*diffs, *us], 2)
        ]
    return QBasis(
        agent=agent,
        expressions=tuple(expressions),
        state_symbols=tuple(states),
        input_symbols=us,
        name=name,
    )


@dataclass(frozen=True)
class QResult(Result):
    """The outcome of a Q-learning run."""

    STATUSES: ClassVar[tuple[str, ...]] = Q_STATUSES

    theta: tuple[FloatArray, ...]
    iterations: int
    history: tuple[tuple[FloatArray, ...], ...]


class _QModel:
    """CasADi pieces: the Euler step, costs, phi and the greedy control of each agent."""

    def __init__(
        self,
        ocp: NetworkOCP,
        bases: Sequence[QBasis],
        step: float,
        discrete: Sequence[DiscreteAgentModel] | None = None,
    ) -> None:
        if ocp.moving:
            raise DimensionError(
                "cooperative Q-learning (report Sec. 5.2) needs a static leader; leader "
                "dynamics are supported by policy iteration"
            )
        if ocp.r_cross:
            raise DimensionError(
                "cooperative Q-learning (report Sec. 5.2) learns Q_i(x, u_i): a cost that weighs "
                "neighbours' inputs (R_ij) is not supported; use policy iteration"
            )
        self.ocp, self.bases, self.step = ocp, tuple(bases), step
        self.x = ca.SX.sym("X", ocp.n_agents * ocp.n_states)
        self.u = [ca.SX.sym(f"u{i}", a.n_inputs) for i, a in enumerate(ocp.agents)]
        if discrete is None:  # the Euler step of the continuous agents
            nxt = self.x + step * ocp.dynamics(self.x, self.u)
        else:
            if len(discrete) != ocp.n_agents or any(d.n_states != ocp.n_states for d in discrete):
                raise DimensionError("discrete: one model per agent, with the agents' n")
            nxt = ca.vertcat(
                *[
                    d.casadi_step()(ocp.agent_state(self.x, i), self.u[i])
                    for i, d in enumerate(discrete)
                ]
            )
        self.next = ca.Function("step", [self.x, *self.u], [nxt])
        self.phi, self.greedy = [], []
        n = ocp.n_states
        for i, b in enumerate(bases):
            table: dict[sympy.Symbol, object] = {}
            for s, a, k in b.state_symbols:
                table[s] = self.x[a * n + k] if a >= 0 else ca.DM(float(ocp.leader[k]))
            for k, s in enumerate(b.input_symbols):
                table[s] = self.u[i][k]
            phi = ca.vertcat(*[_to_casadi(e, table) for e in b.expressions])
            self.phi.append(ca.Function(f"phi{i}", [self.x, self.u[i]], [phi]))
            theta = ca.SX.sym("theta", b.size)
            q = ca.dot(phi, theta)
            grad = ca.gradient(q, self.u[i])
            hess = ca.jacobian(grad, self.u[i])
            at_zero = ca.substitute(grad, self.u[i], ca.DM.zeros(self.u[i].shape[0]))
            hess0 = ca.substitute(hess, self.u[i], ca.DM.zeros(self.u[i].shape[0]))
            # Q is quadratic in u: its stationary point solves hess u = -grad(0)
            self.greedy.append(ca.Function(f"pi{i}", [self.x, theta], [at_zero, hess0]))
        self.costs = [
            ca.Function(f"r{i}", [self.x, self.u[i]], [ocp.running_cost(i, self.x, self.u[i])])
            for i in range(ocp.n_agents)
        ]


def q_bellman_function(
    ocp: NetworkOCP,
    bases: Sequence[QBasis],
    i: int,
    *,
    step: float,
    gamma: float,
    discrete: Sequence[DiscreteAgentModel] | None = None,
) -> ca.Function:
    """The discrete Q-Bellman residual of Sec. 5.2 for agent i as a CasADi Function
    ``(X, u_0..u_{N-1}, u_i', theta_i) -> r_i(X, u_i) + gamma Q_i(X', u_i') - Q_i(X, u_i)``,
    X' the step under the inputs; ``.map(S)`` evaluates batches."""
    model = _QModel(ocp, bases, step, discrete)
    theta = ca.SX.sym("theta", bases[i].size)
    u_next = ca.SX.sym("u_next", ocp.agents[i].n_inputs)
    x_next = model.next(model.x, *model.u)
    q_now = ca.dot(model.phi[i](model.x, model.u[i]), theta)
    q_next = ca.dot(model.phi[i](x_next, u_next), theta)
    r = model.costs[i](model.x, model.u[i])
    return ca.Function(
        f"qbellman{i}", [model.x, *model.u, u_next, theta], [r + gamma * q_next - q_now]
    )


def _argmin(model: _QModel, i: int, x: FloatArray, theta: FloatArray) -> FloatArray | None:
    """The minimiser of agent i's Q-function at x, or None when it has none (the Hessian in u
    is not positive definite, e.g. theta = 0)."""
    grad, hess = (np.asarray(v, dtype=np.float64) for v in model.greedy[i](x, theta))
    hess = np.atleast_2d(hess)
    if not np.all(np.linalg.eigvalsh(0.5 * (hess + hess.T)) > 0):
        return None
    return np.asarray(-np.linalg.solve(hess, grad.ravel()), dtype=np.float64)


def _act(model: _QModel, i: int, x: FloatArray, theta: FloatArray) -> tuple[FloatArray, bool]:
    """argmin Q, or u = 0 when Q has no minimiser (reported as a count)."""
    u = _argmin(model, i, x, theta)
    return (np.zeros(model.ocp.agents[i].n_inputs), False) if u is None else (u, True)


def _controls(model: _QModel, x: FloatArray, theta: Sequence[FloatArray]) -> list[FloatArray]:
    return [_act(model, i, x, theta[i])[0] for i in range(len(theta))]


def q_policy_iteration(
    ocp: NetworkOCP,
    bases: Sequence[QBasis],
    initial: Sequence[FloatArray],
    *,
    step: float,
    gamma: float = 0.98,
    samples: int = 200,
    exploration: float = 0.5,
    box: float = 1.0,
    max_iterations: int = 30,
    epsilon: float = 1e-14,
    seed: int = 0,
    discrete: Sequence[DiscreteAgentModel] | None = None,
) -> QResult:
    """Q-function policy iteration (report 5.2.2) with batch least squares as the projection.

    Policy evaluation: theta_i solves, in least squares over sample pairs (X, u_i),
    ``phi_i(X, u_i)^T theta_i = r_i(X, u_i) + gamma phi_i(X', pi_i(X'))^T theta_i`` with X' the
    step under u_i (explored: the greedy action plus noise) and the others' greedy actions - the
    Euler step of the agents, or ``discrete`` models ``x(k+1) = f(x(k), u(k))`` when given.
    Policy improvement: ``pi_i = argmin_u phi_i^T theta_i``.  ``initial`` are starting thetas
    whose greedy policies should be stabilising.
    """
    if not (0 < gamma <= 1) or step <= 0:
        raise ValueError("gamma must be in (0, 1] and step > 0")
    model = _QModel(ocp, bases, step, discrete)
    rng = np.random.default_rng(seed)
    theta = [np.asarray(t, dtype=np.float64) for t in initial]
    dim = ocp.n_agents * ocp.n_states
    history: list[tuple[FloatArray, ...]] = []
    for it in range(1, max_iterations + 1):
        new = []
        for i in range(ocp.n_agents):
            rows, targets = [], []
            for _ in range(samples):
                x = rng.uniform(-box, box, dim)
                acts = _controls(model, x, theta)
                acts[i] = acts[i] + exploration * rng.standard_normal(acts[i].shape)
                x_next = np.asarray(model.next(x, *acts)).ravel()
                u_next = _act(model, i, x_next, theta[i])[0]
                phi = np.asarray(model.phi[i](x, acts[i])).ravel()
                phi_next = np.asarray(model.phi[i](x_next, u_next)).ravel()
                rows.append(phi - gamma * phi_next)
                targets.append(float(model.costs[i](x, acts[i])))
            a, z = np.asarray(rows), np.asarray(targets)
            if np.linalg.matrix_rank(a) < bases[i].size:
                return QResult(
                    "excitation_lost",
                    False,
                    f"excitation lost: agent {i}, iteration {it}",
                    tuple(theta),
                    it - 1,
                    tuple(history),
                )
            new.append(np.linalg.lstsq(a, z, rcond=None)[0])
        change = max(float(np.sum((a - b) ** 2)) for a, b in zip(new, theta, strict=True))
        theta = new
        history.append(tuple(theta))
        if change <= epsilon:
            return QResult(
                "converged", True, f"converged in {it} iterations", tuple(theta), it, tuple(history)
            )
    return QResult(
        "max_iterations",
        False,
        f"no convergence in {max_iterations} iterations",
        tuple(theta),
        max_iterations,
        tuple(history),
    )


def td_q_learning(
    ocp: NetworkOCP,
    bases: Sequence[QBasis],
    x0: FloatArray,
    *,
    step: float,
    steps: int,
    gamma: float = 0.98,
    alpha: float = 0.5,
    exploration: float = 0.0,
    initial: Sequence[FloatArray] | None = None,
    seed: int = 0,
    discrete: Sequence[DiscreteAgentModel] | None = None,
) -> tuple[QResult, FloatArray, FloatArray]:
    """Steps 1-8 of report 5.2.2: the TD rule (41) with the parametric Q-function, online.

    ``theta_i(k+1) = theta_i(k) + alpha [r_i + gamma phi_i(k+1)^T theta_i - phi_i(k)^T theta_i]
    phi_i(k)``, the action ``u_i(k+1) = argmin_u Q_i`` plus exploration noise (``u = 0`` while Q
    has no minimiser, as at theta = 0); ``u_i(0) = 0``, ``theta_i(0) = 0`` unless ``initial``
    is given.  States beyond 1e8 stop the run with status ``diverged``.  Returns the result,
    the states (steps+1, N n) and the inputs (steps, N).
    """
    # Long on purpose: the TD rule (41): data loop, update and divergence status share the running
    # estimate.
    model = _QModel(ocp, bases, step, discrete)
    rng = np.random.default_rng(seed)
    theta = [
        np.zeros(b.size) if initial is None else np.asarray(initial[i], float).copy()
        for i, b in enumerate(bases)
    ]
    x = np.asarray(x0, dtype=np.float64).ravel()
    u = [np.zeros(a.n_inputs) for a in ocp.agents]
    xs: list[FloatArray] = [x]
    us: list[FloatArray] = []
    history: list[tuple[FloatArray, ...]] = []
    no_minimiser = 0
    for _ in range(steps):
        x_next = np.asarray(model.next(x, *u)).ravel()
        if not np.all(np.isfinite(x_next)) or np.abs(x_next).max() > 1e8:
            return (
                QResult(
                    "diverged",
                    False,
                    f"states diverged at step {len(us)}",
                    tuple(theta),
                    len(us),
                    tuple(history),
                ),
                np.asarray(xs),
                np.asarray(us),
            )
        greedy = [_act(model, i, x_next, theta[i]) for i in range(ocp.n_agents)]
        no_minimiser += sum(not ok for _, ok in greedy)
        u_next = [
            g + exploration * rng.standard_normal(ocp.agents[i].n_inputs)
            for i, (g, _) in enumerate(greedy)
        ]
        for i in range(ocp.n_agents):
            phi = np.asarray(model.phi[i](x, u[i])).ravel()
            phi_next = np.asarray(model.phi[i](x_next, u_next[i])).ravel()
            r = float(model.costs[i](x, u[i]))
            with np.errstate(over="ignore", invalid="ignore"):
                td = r + gamma * phi_next @ theta[i] - phi @ theta[i]
                theta[i] = theta[i] + alpha * td * phi
        if not all(np.all(np.isfinite(t)) for t in theta):
            return (
                QResult(
                    "diverged",
                    False,
                    f"Q weights diverged at step {len(us)}",
                    tuple(theta),
                    len(us),
                    tuple(history),
                ),
                np.asarray(xs),
                np.asarray(us),
            )
        history.append(tuple(t.copy() for t in theta))
        us.append(np.concatenate(u))
        x, u = x_next, u_next
        xs.append(x)
    note = f"; {no_minimiser} agent-steps had no minimiser (u = 0)" if no_minimiser else ""
    return (
        QResult("completed", True, f"{steps} steps{note}", tuple(theta), steps, tuple(history)),
        np.asarray(xs),
        np.asarray(us),
    )
