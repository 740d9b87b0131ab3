"""Multiagent policy iteration (report (29)-(30), Algorithm 1; approximate-PI paper).

Every agent i approximates ``V_i = Phi_i^T theta_i`` and, at iteration l:

1. **policy evaluation** with the joint policy ``u_l``: theta_{i,l} by least squares over
   samples of either

   * ``model``: the policy-evaluation equation (29) at sample states (a model-based residual),
   * ``data`` (Algorithm 1): the integral Bellman equation (33)/(37) over intervals of length
     T along closed-loop trajectories - ``z_i(t_k) = Psi_i(t_k)^T theta_i``, solved by batch
     least squares (38) or by the normalised Kaczmarz rule (31); the integrals exact (CVODES)
     or by the trapezoid rule on samples;
2. **policy improvement** (30)/(39): ``u_{i,l+1} = -1/2 R_i^{-1} g_i^T dPhi_i/dx_i theta_{i,l}``
   (all agents at once);

until ``max_i ||theta_{i,l+1} - theta_{i,l}||^2 <= eps``.

Admissibility (:func:`optcoord.optimal.model_based.admissibility.admissibility`) is decided on the
closed loop linearised at the equilibrium (all agents at the leader, or at the origin).  Without a
leader, consensus is a
subspace of equilibria: when that subspace is invariant under the linearised closed loop
(checked numerically, whatever the agents and however they were listed), the disagreement
dynamics - the closed loop on the quotient by the consensus subspace - must be Hurwitz;
when it is not invariant, the full state must be, and the reason says so.  Both the initial
and the final joint policy are checked.

``converged`` is earned: the weights stopped moving (``epsilon``), the last policy
evaluation was solved to ``evaluation_tolerance`` (relative least-squares residual
``|Xi theta - z| / |z|``; Kaczmarz sweeps are repeated until their normal-equation residual
reaches the same tolerance), and the final policy is admissible.  Statuses
(:data:`PI_STATUSES`): ``converged``; ``max_iterations``; ``not_admissible`` (the initial
policy, with the eigenvalue); ``excitation_lost`` (agent and iteration);
``evaluation_inaccurate`` (the weights stopped, but the evaluation equation is not solved to
tolerance: the basis cannot represent V_i, or the integrals are too coarse; agent and
residual); ``stalled`` (a Kaczmarz estimate did not reach its tolerance; agent, iteration,
residual); ``final_not_admissible`` (the weights stopped at a policy that does not stabilise
the network; its eigenvalue); ``non_finite`` (the model produced NaN or infinite values while
the data were collected: agent, iteration and sample, with its time for ``data``).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from optcoord.errors import DimensionError
from optcoord.optimal.bases import Basis
from optcoord.optimal.model_based.admissibility import admissibility
from optcoord.optimal.model_based.evaluation import (
    evaluation_regression,
    kaczmarz_target,
    solve_evaluation,
)
from optcoord.optimal.model_based.pi_settings import PISettings
from optcoord.optimal.names import PI_METHODS
from optcoord.optimal.ocp import OptimalControlProblem
from optcoord.optimal.residuals import Residuals
from optcoord.results import Result

__all__ = [
    "METHODS",
    "PI_STATUSES",
    "IterationRecord",
    "PIResult",
    "policy_iteration",
]

FloatArray = NDArray[np.float64]

PI_STATUSES = (
    *("converged", "max_iterations", "not_admissible", "excitation_lost"),
    *("evaluation_inaccurate", "stalled", "final_not_admissible", "non_finite"),
)
"""Statuses of :class:`PIResult`; only ``converged`` is a success."""
CONVERGED, MAX_ITERATIONS, NOT_ADMISSIBLE, EXCITATION_LOST = PI_STATUSES[:4]
EVALUATION_INACCURATE, STALLED, FINAL_NOT_ADMISSIBLE, NON_FINITE = PI_STATUSES[4:]

METHODS = PI_METHODS


@dataclass(frozen=True)
class IterationRecord:
    """Diagnostics of one iteration, per agent."""

    theta: tuple[FloatArray, ...]
    rank: tuple[int, ...]
    condition: tuple[float, ...]
    residual_norm: tuple[float, ...]
    probe_values: tuple[FloatArray, ...]
    change: float
    relative_residual: tuple[float, ...] = ()
    """``|Xi theta - z| / |z|`` per agent: how well the evaluation equation was solved."""
    fixed_point_error: tuple[float, ...] = ()
    """Kaczmarz: the estimated relative distance of theta to the fixed point of its sweeps
    (0 for least squares)."""


@dataclass(frozen=True)
class PIResult(Result):
    """The outcome of policy iteration."""

    STATUSES: ClassVar[tuple[str, ...]] = PI_STATUSES
    SUCCESSES: ClassVar[frozenset[str] | None] = frozenset({CONVERGED})

    theta: tuple[FloatArray, ...]
    iterations: int
    history: tuple[IterationRecord, ...]
    bases: tuple[Basis, ...]
    agent: int | None = None
    monotone: bool | None = None


def policy_iteration(
    ocp: OptimalControlProblem,
    bases: Sequence[Basis],
    initial: Sequence[ca.Function] | Sequence[Callable[[ca.SX], ca.SX]],
    *,
    settings: PISettings | None = None,
    probe: FloatArray | None = None,
    progress: Callable[[int, float], None] | None = None,
) -> PIResult:
    """Run multiagent policy iteration from the initial joint policy.

    Parameters
    ----------
    ocp : NetworkOCP
    bases : one Basis per agent
    initial : one policy per agent, CasADi Functions (or callables) ``X -> u_i``
    settings : PISettings
    probe : (P, N n) ndarray, optional
        States at which V_{i,l} is recorded every iteration (Theorem 3 monotonicity).
    progress : callable, optional
        Called with (iteration, change) after each iteration.
    """
    # Long on purpose: Algorithm 1's loop with a status decided at each step (admissibility,
    # excitation, convergence); the steps are functions, the loop keeps the bookkeeping.
    s = settings or PISettings()
    res = Residuals(ocp, bases)
    x = res.x
    policies = [
        p if isinstance(p, ca.Function) else ca.Function(f"u{i}", [x], [p(x)])
        for i, p in enumerate(initial)
    ]
    if len(policies) != ocp.n_agents:
        raise DimensionError(f"initial: expected {ocp.n_agents} policies, got {len(policies)}")
    ok, reason = admissibility(ocp, res, policies)
    if not ok:
        return PIResult(NOT_ADMISSIBLE, False, reason, (), 0, (), tuple(bases))
    rng = np.random.default_rng(s.seed)
    dim = ocp.state_size
    centre = ocp.equilibrium()
    probe_states = (
        centre + rng.uniform(-s.box, s.box, (5, dim))
        if probe is None
        else np.asarray(probe, dtype=np.float64)
    )
    theta = [np.zeros(b.size) for b in bases]
    history: list[IterationRecord] = []
    minimizers = [res.minimizer(i) for i in range(ocp.n_agents)]
    values = [res.value(i) for i in range(ocp.n_agents)]
    # one batch of sample states for all iterations (as least-squares policy iteration does):
    # the iteration is then a fixed map, which converges even when V is not representable
    states = centre + rng.uniform(-s.box, s.box, (s.samples, dim))
    for it in range(1, s.max_iterations + 1):
        new, ranks, conds, norms, relative, fixed = [], [], [], [], [], []
        improved = theta if it > 1 else None  # after the first: policies (30) of these weights
        for i in range(ocp.n_agents):
            rows, targets = evaluation_regression(res, i, policies, states, s, rng, improved)
            bad = _first_non_finite(rows, targets)
            if bad is not None:
                return PIResult(
                    NON_FINITE,
                    False,
                    f"non-finite values: agent {i}, iteration {it}, {_sample_text(bad, s)}: "
                    "the model's dynamics or cost overflowed there",
                    tuple(theta),
                    it - 1,
                    tuple(history),
                    tuple(bases),
                    agent=i,
                )
            solved = solve_evaluation(rows, targets, s, theta[i])
            if solved is None:
                return PIResult(
                    EXCITATION_LOST,
                    False,
                    f"excitation lost: agent {i}, iteration {it}: the regressors "
                    f"have rank {np.linalg.matrix_rank(rows)} < {bases[i].size} "
                    "basis functions",
                    tuple(theta),
                    it - 1,
                    tuple(history),
                    tuple(bases),
                    agent=i,
                )
            th, rank, cond, norm, rel, kaczmarz = solved
            new.append(th)
            ranks.append(rank)
            conds.append(cond)
            norms.append(norm)
            relative.append(rel)
            fixed.append(kaczmarz)
        change = max(float(np.sum((a - b) ** 2)) for a, b in zip(new, theta, strict=True))
        theta = new
        probes = tuple(
            np.asarray([float(values[i](p, theta[i])) for p in probe_states])
            for i in range(ocp.n_agents)
        )
        history.append(
            IterationRecord(
                tuple(theta),
                tuple(ranks),
                tuple(conds),
                tuple(norms),
                probes,
                change,
                tuple(relative),
                tuple(fixed),
            )
        )
        if progress is not None:
            progress(it, change)
        policies = [
            ca.Function(f"u{i}", [x], [minimizers[i](x, ca.DM(theta[i]))])
            for i in range(ocp.n_agents)
        ]
        if it > 1 and change <= s.epsilon:
            status, message, agent = _earned(ocp, res, policies, history[-1], s)
            return PIResult(
                status,
                status == CONVERGED,
                f"weights stopped in {it} iterations (change {change:.3g}); {message}",
                tuple(theta),
                it,
                tuple(history),
                tuple(bases),
                agent=agent,
                monotone=_monotone(history),
            )
    return PIResult(
        MAX_ITERATIONS,
        False,
        f"no convergence in {s.max_iterations} iterations (last change {history[-1].change:.3g})",
        tuple(theta),
        s.max_iterations,
        tuple(history),
        tuple(bases),
        monotone=_monotone(history),
    )


def _first_non_finite(rows: FloatArray, targets: FloatArray) -> int | None:
    """The first regression row (sample) holding a NaN or an infinity, or None."""
    ok = np.isfinite(rows).all(axis=1) & np.isfinite(targets).ravel()
    return None if ok.all() else int(np.flatnonzero(~ok)[0])


def _sample_text(row: int, s: PISettings) -> str:
    """Where regression row ``row`` was collected: a sample state, or a time on a trajectory."""
    if s.method == "model":
        return f"sample state {row}"
    interval, trajectory = divmod(row, s.samples)  # rows are stacked interval by interval
    return (
        f"trajectory {trajectory}, t = {interval * s.period:g} s to {(interval + 1) * s.period:g} s"
    )


def _earned(
    ocp: OptimalControlProblem,
    res: Residuals,
    policies: Sequence[ca.Function],
    last: IterationRecord,
    s: PISettings,
) -> tuple[str, str, int | None]:
    """The status of weights that stopped moving: ``converged`` only if the final policy is
    admissible and the last evaluation was solved to tolerance."""
    ok, reason = admissibility(ocp, res, policies, which="final")
    if not ok:
        return FINAL_NOT_ADMISSIBLE, reason, None
    target = kaczmarz_target(s)
    if s.update == "kaczmarz" and max(last.fixed_point_error) > target:
        worst = int(np.argmax(last.fixed_point_error))
        return (
            STALLED,
            f"but agent {worst}'s Kaczmarz estimate stalled: after {s.max_sweeps} sweeps its "
            f"estimated distance to the fixed point is {last.fixed_point_error[worst]:.3g} > "
            f"{target:.3g} (least-squares residual {last.relative_residual[worst]:.3g})",
            worst,
        )
    worst = int(np.argmax(last.relative_residual))
    rel = last.relative_residual[worst]
    if rel > s.evaluation_tolerance:
        return (
            EVALUATION_INACCURATE,
            f"but the evaluation equation is not solved: agent {worst}'s relative residual "
            f"|Xi theta - z| / |z| = {rel:.3g} > {s.evaluation_tolerance:g} "
            f"(rank {last.rank[worst]}, condition {last.condition[worst]:.3g}); the basis cannot "
            f"represent V_{worst} or the integrals are too coarse",
            worst,
        )
    return (
        CONVERGED,
        f"converged: evaluation residuals <= {rel:.3g} (tolerance {s.evaluation_tolerance:g}); "
        f"{reason}",
        None,
    )


def _monotone(history: Sequence[IterationRecord]) -> bool:
    """Theorem 3 (31), recorded: V_{i,l+1} <= V_{i,l} on the probe set (relative 1e-9)."""
    for a, b in itertools.pairwise(history):
        for va, vb in zip(a.probe_values, b.probe_values, strict=True):
            if np.any(vb > va + 1e-9 * (1 + np.abs(va))):
                return False
    return True
