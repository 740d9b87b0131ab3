"""On-policy policy evaluation on a record: Algorithm 1's step (35)-(38) with g and no f.

When a record was made by the policy being evaluated, along it
``V_i(x(t_b)) - V_i(x(t_a)) = -int r_i(x, u_i) dt`` (the integral Bellman equation (37)) with
the recorded inputs, so ``theta_i`` is one least-squares problem on the recorded intervals and
needs neither f nor g; the improvement (39) ``u_i = -1/2 R_i^{-1} g_i^T dV_i/dx_i`` needs g_i,
taken from the problem file.  One record evaluates one policy: the next iteration of the
on-policy algorithm needs a record made under the improved policy (``optcoord record`` with
that policy), which is what off-policy learning (:mod:`optcoord.optimal.from_data.off_policy`)
avoids.

The record is checked against the policy: where the recorded inputs differ from the policy at
the recorded states by more than ``on_policy_tolerance`` (relative), the status is
``not_on_policy`` with the agent, the time and the difference - the weights are then the value
of whatever behaviour made the record, not of the policy.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import sympy
from numpy.typing import NDArray

from optcoord.model.records import Record
from optcoord.optimal.bases import Basis
from optcoord.optimal.from_data.off_policy import (
    OffPolicySettings,
    RecordRegression,
    interval_edges,
)
from optcoord.optimal.from_data.regression import diagnostics as regression_diagnostics
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.quadrature import integrals_between
from optcoord.results import Result

__all__ = ["ON_POLICY_STATUSES", "OnPolicyResult", "evaluate_on_policy"]

FloatArray = NDArray[np.float64]

ON_POLICY_STATUSES = ("evaluated", "not_on_policy", "excitation_lost", "evaluation_inaccurate")
"""Statuses of :class:`OnPolicyResult`; only ``evaluated`` is a success."""


@dataclass(frozen=True)
class OnPolicyResult(Result):
    """The value of the recorded policy and its improvement.

    Attributes
    ----------
    status, success, message
    theta : tuple of (P_i,) ndarray
        ``V_i = Phi_i^T theta_i`` of the policy that made the record.
    improved : tuple of list of sympy.Expr
        ``u_i = -1/2 R_i^{-1} g_i^T dV_i/dx_i`` per agent, in the basis's symbols.
    diagnostics : tuple of dict
        Per agent: ``rank``, ``unknowns``, ``intervals``, ``condition``,
        ``informative_share``, ``residual``,
        ``policy_difference`` (largest relative ``|u_recorded - policy|``).
    """

    STATUSES: ClassVar[tuple[str, ...]] = ON_POLICY_STATUSES
    SUCCESSES: ClassVar[frozenset[str] | None] = frozenset({"evaluated"})

    theta: tuple[FloatArray, ...]
    improved: tuple[list[sympy.Expr], ...]
    diagnostics: tuple[dict[str, Any], ...]


def evaluate_on_policy(
    record: Record,
    ocp: NetworkOCP,
    bases: Sequence[Basis],
    policies: Sequence[Callable[[FloatArray], FloatArray]],
    settings: OffPolicySettings | None = None,
    *,
    on_policy_tolerance: float = 1e-6,
) -> OnPolicyResult:
    """Evaluate the policy that made ``record`` and improve it (module docstring).

    ``ocp``'s agents must give g (f is never read); ``policies`` are the joint policies the
    record should have been made by, checked against the recorded inputs.
    """
    s = settings or OffPolicySettings()
    n_agents = ocp.n_agents
    states, _ = ocp.record_samples(record, s.interval + 1)
    edges = interval_edges(record, s.interval)
    thetas, improved, diagnostics = [], [], []
    status, message = "evaluated", ""
    for i in range(n_agents):
        part = RecordRegression(i, ocp, bases[i], record, states, edges, s, ())
        u_i = record.u[:, i]
        expected = np.asarray(policies[i](states), dtype=np.float64)
        gap = float(np.abs(u_i - expected).max() / (1.0 + np.abs(u_i).max()))
        start, end = edges
        a = part.phi[end] - part.phi[start]
        cost = part.running_cost(record.u)[:, None]
        b = -integrals_between(record.t, cost, start, end, s.quadrature)
        theta = np.asarray(np.linalg.lstsq(a, b[:, 0], rcond=None)[0], dtype=np.float64)
        scale = max(float(np.linalg.norm(b)), 1e-300)
        diag = regression_diagnostics(i, a, s.rank_tolerance) | {
            "residual": float(np.linalg.norm(a @ theta - b[:, 0])) / scale,
            "policy_difference": gap,
        }
        diagnostics.append(diag)
        thetas.append(theta)
        improved.append(_improvement(ocp, i, part, theta))
        if status == "evaluated":
            found = _problem(i, diag, u_i - expected, record.t, s, on_policy_tolerance)
            if found is not None:
                status, message = found
    if status == "evaluated":
        message = f"evaluated the recorded policy of {n_agents} agent(s) and improved it (39)"
    return OnPolicyResult(
        status, status == "evaluated", message, tuple(thetas), tuple(improved), tuple(diagnostics)
    )


def _problem(
    i: int,
    diag: dict[str, Any],
    difference: FloatArray,
    t: FloatArray,
    s: OffPolicySettings,
    tolerance: float,
) -> tuple[str, str] | None:
    """The first reason agent i's evaluation is not a result: off-policy record, lost
    excitation, inaccurate evaluation."""
    if diag["policy_difference"] > tolerance:
        k = int(np.argmax(np.abs(difference).max(axis=1)))
        return "not_on_policy", (
            f"agent {i}: the record was not made by the policy being evaluated (at t = "
            f"{t[k]:g} its input differs by {diag['policy_difference']:.3g} relative); the "
            "weights are the value of the recorded behaviour - use off-policy learning for it"
        )
    if diag["rank"] < diag["unknowns"]:
        return "excitation_lost", (
            f"excitation lost, agent {i}: rank {diag['rank']} of {diag['unknowns']} unknowns "
            f"(condition {diag['condition']:.3g}); record more episodes or probe"
        )
    if diag["residual"] > s.evaluation_tolerance:
        return "evaluation_inaccurate", (
            f"agent {i}: the evaluation residual is {diag['residual']:.3g} > "
            f"{s.evaluation_tolerance:g}: the basis or the integrals cannot represent V_i"
        )
    return None


def _improvement(
    ocp: NetworkOCP, i: int, part: RecordRegression, theta: FloatArray
) -> list[sympy.Expr]:
    """(39): ``-1/2 R_i^{-1} g_i(x_i)^T dV_i/dx_i`` in the basis's symbols."""
    agent = ocp.agents[i]
    x, _, _, g = agent.sympy_model()
    mine = [v for v in part.own if str(v).startswith(f"x{i}_")]
    g = g.subs(dict(zip(list(x), mine, strict=True)))
    value = sum(
        (c * e for c, e in zip(theta.tolist(), part.expressions, strict=True)), sympy.S.Zero
    )
    grad = sympy.Matrix([sympy.diff(value, v) for v in mine])
    r_inv = sympy.Matrix(np.linalg.inv(ocp.r[i]).tolist())
    return [sympy.expand(e) for e in -sympy.Rational(1, 2) * r_inv * g.T * grad]
