"""How close to optimal are the iterates of policy iteration? (report Sec. 5.1, Theorem 3)

For each iterate l, agent i and initial state x0 this module computes, from the iterate's
weights and the problem alone (it never imports ``optcoord.optimal.policy_iteration``):

* ``claimed``: the learner's own value ``V_{i,l}(x0) = Phi_i(x0)^T theta_{i,l}``;
* ``actual``: the cost J_i of the joint policy ``u_{j,l+1} = -1/2 R_j^{-1} g_j^T dV_{j,l}/dx_j``
  from x0, by CVODES over a long horizon (tolerances 1e-12; the running cost left at the end is
  reported as the tail);
* ``best_response``: agent i's optimal cost with the others at their policies, by direct
  collocation (:mod:`optcoord.optimal.collocation`, IPOPT; a failed solve is a status, never a number);
* ``gap = actual - best_response``: agent i's epsilon-Nash gap;
* in the LQ case, the Riccati best response and the Nash value (:mod:`optcoord.optimal.lq_oracles`);
* the HJB residual ``H_i(X, u_i*, u_{-i})`` on sample states (max and RMS).

Verdicts: ``converged`` (the weights stopped moving), ``monotone`` (Theorem 3 (31): claimed
values non-increasing over the iterations), ``nash_gap`` (final gap within tolerance).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.optimal.bases import Basis
from optcoord.optimal.collocation import CollocationBestResponse, CollocationSettings
from optcoord.optimal.network_ocp import NetworkOCP
from verify.verdict import Verdict

__all__ = ["AgentComparison", "OptimalityComparison", "compare_iterates"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class AgentComparison:
    """One (iterate, agent, initial state)."""

    iteration: int
    agent: int
    state: int
    claimed: float
    actual: float
    best_response: float
    gap: float
    status: str
    tail: float
    best_response_tail: float
    hjb_max: float
    hjb_rms: float
    riccati_best_response: float | None = None
    nash_value: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class OptimalityComparison:
    """All rows, the initial states and the three verdicts."""

    rows: tuple[AgentComparison, ...]
    initial_states: FloatArray
    converged: Verdict
    monotone: Verdict
    nash_gap: Verdict

    def iteration(self, l: int) -> list[AgentComparison]:
        return [r for r in self.rows if r.iteration == l]


class _Pieces:
    """The policies, closed loop and HJB residual of one iterate, derived here."""

    def __init__(self, ocp: NetworkOCP, bases: Sequence[Basis], thetas: Sequence[Any]) -> None:
        self.ocp = ocp
        n = ocp.n_states
        self.x = ca.SX.sym("X", ocp.n_agents * n)
        self.values, self.grads, self.inputs = [], [], []
        symbolic = any(isinstance(t, ca.SX) for t in thetas)
        for i, (basis, theta) in enumerate(zip(bases, thetas, strict=True)):
            weights = theta if isinstance(theta, ca.SX) else ca.DM(theta)
            v = ca.dot(basis.casadi(self.x, ocp.leader), weights)
            grad = ca.gradient(v, self.x)
            _, g = ocp.agents[i].casadi_functions()
            u = -0.5 * ca.solve(
                ca.DM(ocp.r[i]), g(self.x[i * n : (i + 1) * n]).T @ grad[i * n : (i + 1) * n]
            )
            if not symbolic:
                self.values.append(ca.Function(f"V{i}", [self.x], [v]))
            self.grads.append(grad)
            self.inputs.append(u)
        if symbolic:  # only the inputs are wanted (as functions of the weights)
            return
        self.policies = [ca.Function(f"u{i}", [self.x], [u]) for i, u in enumerate(self.inputs)]
        xdot = ocp.dynamics(self.x, self.inputs)
        self.hjb = [
            ca.Function(
                f"H{i}",
                [self.x],
                [ocp.running_cost(i, self.x, self.inputs[i]) + ca.dot(self.grads[i], xdot)],
            )
            for i in range(ocp.n_agents)
        ]

    def actual_costs(self, x0: FloatArray, horizon: float) -> tuple[FloatArray, FloatArray]:
        """J_i of the joint policy from x0 (CVODES), and the running costs left at the end."""
        ocp = self.ocp
        costs = ca.SX.sym("c", ocp.n_agents)
        rates = [ocp.running_cost(i, self.x, self.inputs[i]) for i in range(ocp.n_agents)]
        ode = {
            "x": ca.vertcat(self.x, costs),
            "ode": ca.vertcat(ocp.dynamics(self.x, self.inputs), *rates),
        }
        flow = ca.integrator(
            "closed_loop", "cvodes", ode, 0.0, horizon, {"abstol": 1e-13, "reltol": 1e-12}
        )
        end = np.asarray(flow(x0=np.concatenate([x0, np.zeros(ocp.n_agents)]))["xf"]).ravel()
        nx = self.x.shape[0]
        tail = np.asarray(ca.Function("r", [self.x], [ca.vertcat(*rates)])(end[:nx])).ravel()
        return end[nx:], tail


def compare_iterates(
    ocp: NetworkOCP,
    bases: Sequence[Basis],
    iterates: Sequence[Sequence[ArrayLike]],
    initial_states: ArrayLike,
    *,
    collocation: CollocationSettings | None = None,
    horizon: float = 40.0,
    samples: int = 200,
    gap_tolerance: float = 1e-4,
    tail_tolerance: float = 1e-9,
    change_tolerance: float = 1e-10,
    lq: Any = None,
    seed: int = 0,
    progress: Any = None,
) -> OptimalityComparison:
    """Compare every iterate with the references (module docstring).

    Parameters
    ----------
    iterates : per iteration, one theta per agent (e.g. ``[rec.theta for rec in history]``)
    initial_states : (S, N n) array_like
    lq : optcoord.optimal.lq_oracles.LQNetwork, optional
        For linear agents: adds the Riccati best response and the Nash value.
    gap_tolerance : float
        Relative: the final iterate passes when ``gap <= tol * (1 + best_response)``.
    tail_tolerance : float
        The stated bound on the neglected tail: the running cost left at the end of the
        horizons (of the actual closed loop and of the best response) must be below
        ``tail_tolerance * (1 + best_response)``, else the gap verdict fails and says so.
    progress : callable, optional
        Called with (iterate, count) after each iterate (long reports show progress).
    """
    x0s = np.atleast_2d(np.asarray(initial_states, dtype=np.float64))
    dim = ocp.n_agents * ocp.n_states
    if x0s.shape[1] != dim:
        raise ValueError(f"initial_states: expected rows of {dim} numbers, got {x0s.shape}")
    rng = np.random.default_rng(seed)
    centre = np.tile(ocp.leader if ocp.pinning.any() else np.zeros(ocp.n_states), ocp.n_agents)
    sample_states = centre + rng.uniform(-1, 1, (samples, dim))
    settings = collocation or CollocationSettings()
    rows: list[AgentComparison] = []
    nash = _nash(lq) if lq is not None else None
    solvers = _parametric_solvers(ocp, bases, settings)
    for l, thetas in enumerate(iterates):
        pieces = _Pieces(ocp, bases, [np.asarray(t, dtype=np.float64) for t in thetas])
        gains = _linear_gains(pieces) if lq is not None else None
        flat = np.concatenate([np.asarray(t, dtype=np.float64).ravel() for t in thetas])
        for i in range(ocp.n_agents):
            hjb = np.asarray(pieces.hjb[i].map(samples)(sample_states.T)).ravel()
            solver = solvers[i]
            riccati = _riccati(lq, i, gains) if gains is not None else None
            for s, x0 in enumerate(x0s):
                actual, tail = pieces.actual_costs(x0, horizon)
                br = solver.solve(x0, parameters=flat)
                best = br.cost if br.success else float("nan")
                rows.append(
                    AgentComparison(
                        iteration=l,
                        agent=i,
                        state=s,
                        claimed=float(pieces.values[i](x0)),
                        actual=float(actual[i]),
                        best_response=best,
                        gap=float(actual[i] - best) if br.success else float("nan"),
                        status=br.status,
                        tail=float(tail[i]),
                        best_response_tail=float(br.final_running_cost),
                        hjb_max=float(np.abs(hjb).max()),
                        hjb_rms=float(np.sqrt(np.mean(hjb**2))),
                        riccati_best_response=(
                            float(x0 @ riccati @ x0) if riccati is not None else None
                        ),
                        nash_value=(float(x0 @ nash[i] @ x0) if nash is not None else None),
                    )
                )
    return OptimalityComparison(
        rows=tuple(rows),
        initial_states=x0s,
        converged=_converged(iterates, change_tolerance),
        monotone=_monotone(rows, len(iterates)),
        nash_gap=_gap_verdict(rows, len(iterates) - 1, gap_tolerance, tail_tolerance),
    )


def _parametric_solvers(
    ocp: NetworkOCP, bases: Sequence[Basis], settings: CollocationSettings
) -> list[CollocationBestResponse]:
    """One best-response NLP per agent with every agent's weights as a parameter, built once
    for all iterates (the policies are -1/2 R_j^{-1} g_j^T dPhi_j/dx_j theta_j)."""
    sizes = [b.size for b in bases]
    p = ca.SX.sym("P", sum(sizes))
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    thetas = [p[int(offsets[j]) : int(offsets[j + 1])] for j in range(len(bases))]
    pieces = _Pieces(ocp, bases, thetas)  # symbolic weights
    policies = [ca.Function(f"u{j}", [pieces.x, p], [u]) for j, u in enumerate(pieces.inputs)]
    return [
        CollocationBestResponse(
            ocp, i, policies, settings=settings, policy_parameters=int(p.shape[0])
        )
        for i in range(ocp.n_agents)
    ]


def _linear_gains(pieces: _Pieces) -> list[FloatArray]:
    zero = np.zeros(pieces.x.shape[0])
    return [
        -np.asarray(ca.Function("K", [pieces.x], [ca.jacobian(u, pieces.x)])(zero))
        for u in pieces.inputs
    ]


def _riccati(lq: Any, i: int, gains: Sequence[FloatArray]) -> FloatArray | None:
    from optcoord.optimal.lq_oracles import best_response

    result = best_response(lq, i, gains)
    return result.p if result.success else None


def _nash(lq: Any) -> tuple[FloatArray, ...] | None:
    from optcoord.optimal.lq_oracles import nash_equilibrium

    n = lq.n_agents * lq.n_states
    start = [np.zeros((b.shape[1], n)) for b in lq.b]
    for i, b in enumerate(lq.b):  # a stabilising consensus start: follow every neighbour
        for (l, j), _ in lq.q.items():
            if l == i:
                start[i][:, i * lq.n_states : (i + 1) * lq.n_states] += b.T
                start[i][:, j * lq.n_states : (j + 1) * lq.n_states] -= b.T
    result = nash_equilibrium(lq, start)
    return result.values if result.success else None


def _converged(iterates: Sequence[Sequence[ArrayLike]], tol: float) -> Verdict:
    if len(iterates) < 2:
        return Verdict(
            "converged",
            False,
            float("nan"),
            tol,
            None,
            {"reason": "fewer than two iterates"},
            "fewer than two iterates",
        )
    last, prev = iterates[-1], iterates[-2]
    change = max(
        float(np.sum((np.asarray(a) - np.asarray(b)) ** 2)) for a, b in zip(last, prev, strict=True)
    )
    holds = change <= tol
    return Verdict(
        "converged",
        holds,
        tol - change,
        tol,
        {"last_change": change} if holds else None,
        None if holds else {"last_change": change},
        f"last change of the weights {change:.3g} ({'<=' if holds else '>'} {tol:g})",
    )


def _monotone(rows: Sequence[AgentComparison], count: int) -> Verdict:
    """Theorem 3 (31): claimed V_{i,l+1}(x0) <= V_{i,l}(x0)."""
    worst, where = 0.0, None
    for r in rows:
        if r.iteration == 0:
            continue
        prev = next(
            p
            for p in rows
            if (p.iteration, p.agent, p.state) == (r.iteration - 1, r.agent, r.state)
        )
        rise = r.claimed - prev.claimed
        if rise > worst + 1e-12 * (1 + abs(prev.claimed)):
            worst, where = rise, r
    if where is None:
        return Verdict(
            "monotone (Theorem 3)",
            True,
            0.0,
            0.0,
            {"iterations": count},
            None,
            "claimed values never rose over the iterations",
        )
    return Verdict(
        "monotone (Theorem 3)",
        False,
        -worst,
        0.0,
        None,
        {
            "first_iteration": where.iteration,
            "first_agent": where.agent,
            "state": where.state,
            "rise": worst,
        },
        f"V_{{{where.agent},l}} rose by {worst:.3g} at iteration {where.iteration}",
    )


def _gap_verdict(
    rows: Sequence[AgentComparison], last: int, tol: float, tail_tol: float
) -> Verdict:
    final = [r for r in rows if r.iteration == last]
    long_tail = [
        r
        for r in final
        if r.status == "Solve_Succeeded"
        and max(r.tail, r.best_response_tail) > tail_tol * (1 + abs(r.best_response))
    ]
    if long_tail:
        r = long_tail[0]
        return Verdict(
            "epsilon-Nash gap",
            False,
            float("nan"),
            tol,
            None,
            {"first_agent": r.agent, "state": r.state, "tail": max(r.tail, r.best_response_tail)},
            f"agent {r.agent}: the running cost left at the end of the horizon "
            f"({max(r.tail, r.best_response_tail):.3g}) is above the stated bound "
            f"{tail_tol:g} x (1 + cost): lengthen the horizon",
        )
    failed = [r for r in final if r.status != "Solve_Succeeded"]
    if failed:
        r = failed[0]
        return Verdict(
            "epsilon-Nash gap",
            False,
            float("nan"),
            tol,
            None,
            {"first_agent": r.agent, "state": r.state, "status": r.status},
            f"best response of agent {r.agent} failed: IPOPT {r.status}",
        )
    margins = [tol * (1 + abs(r.best_response)) - r.gap for r in final]
    worst = int(np.argmin(margins))
    r = final[worst]
    holds = margins[worst] >= 0
    return Verdict(
        "epsilon-Nash gap",
        holds,
        float(margins[worst]),
        tol,
        {"largest_gap": r.gap, "agent": r.agent} if holds else None,
        None if holds else {"first_agent": r.agent, "state": r.state, "gap": r.gap},
        f"largest gap {r.gap:.3g} (agent {r.agent}, state {r.state}); tolerance {tol:g} relative",
    )
