"""Admissibility of joint feedback policies (the precondition of report (29)-(30)).

A joint policy is admissible when its closed loop, linearised at the equilibrium (all agents at
the leader, or at the origin), is asymptotically stable - to consensus when there is no leader.
Without a leader, consensus is a subspace of equilibria; :func:`admissibility` tests it for
invariance numerically and then judges the disagreement dynamics (the quotient by that
subspace), whatever the agents are and however they were listed.  :func:`default_policies`
finds an admissible consensus feedback when a problem gives none.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.ocp import OptimalControlProblem
from optcoord.optimal.residuals import Residuals

__all__ = [
    "INVARIANCE_TOLERANCE",
    "admissibility",
    "default_game_policies",
    "default_policies",
]

FloatArray = NDArray[np.float64]

INVARIANCE_TOLERANCE = 1e-9
"""Relative leak ``|W^T A T_c| / (1 + |A|)`` below which the consensus subspace counts as
invariant under the linearised closed loop A."""


def _tracking_error(
    ocp: OptimalControlProblem, a: FloatArray, drift: FloatArray, which: str
) -> tuple[FloatArray, str | None]:
    """The Jacobian of the tracking errors e_i = x_i - x_0 on themselves (leader dynamics), and
    why the policy does not follow the leader, if it does not.

    In (e, x_0) coordinates the closed loop is block triangular (x_0' does not depend on e).
    Following the leader needs e = 0 invariant: no error derivative at e = 0 (``drift``, the
    closed loop's X' there) and no drive of e by x_0 (the e <- x_0 block), both relative to
    1e-9."""
    big_n, n = ocp.n_agents, ocp.n_states
    m = np.eye(ocp.state_size)
    m[: big_n * n, big_n * n :] = np.kron(np.ones((big_n, 1)), np.eye(n))
    full: FloatArray = np.asarray(np.linalg.solve(m, a @ m), dtype=np.float64)
    scale = 1.0 + float(np.abs(a).max())
    error_drift = np.linalg.solve(m, drift)[: big_n * n]
    driven = float(np.abs(full[: big_n * n, big_n * n :]).max())
    if np.abs(error_drift).max() > 1e-9 * scale * (1.0 + float(np.abs(ocp.leader).max())):
        k = int(np.argmax(np.abs(error_drift)))
        return full, (
            f"the {which} policy does not follow the leader: with every agent on it, agent "
            f"{k // n}'s tracking error still moves (e' = {error_drift[k]:.3g}, state {k % n})"
        )
    if driven > 1e-9 * scale:
        return full, (
            f"the {which} policy does not follow the leader: its tracking errors are driven "
            f"by the leader's state (coupling up to {driven:.3g}); feed back x_i - x_0"
        )
    return np.asarray(full[: big_n * n, : big_n * n]), None


def admissibility(
    ocp: OptimalControlProblem,
    residuals: Residuals,
    policies: Sequence[ca.Function],
    *,
    which: str = "initial",
) -> tuple[bool, str]:
    """Is the closed loop of ``policies`` locally asymptotically stable (to consensus)?

    The closed loop is linearised at the equilibrium.  With a leader, or one agent, the full
    state must be Hurwitz.  Without a leader the consensus subspace
    ``C = span(1 (x) I_n)`` is tested for invariance, numerically: with ``T_c`` and ``W``
    orthonormal bases of C and of its complement, C is invariant when
    ``|W^T A T_c| <= INVARIANCE_TOLERANCE (1 + |A|)``; the disagreement dynamics ``W^T A W``
    (the quotient by C) must then be Hurwitz.  Otherwise the full state must be, and the
    reason says that C is not invariant.
    """
    x = residuals.x
    closed = ca.Function("cl", [x], [ca.jacobian(ocp.dynamics(x, [p(x) for p in policies]), x)])
    a = np.asarray(closed(ocp.equilibrium()), dtype=np.float64)
    if not np.all(np.isfinite(a)):
        row = int(np.flatnonzero(~np.isfinite(a).all(axis=1))[0])
        return False, (
            f"the {which} policy's closed loop is not finite at the equilibrium (t = 0): "
            f"agent {row // ocp.n_states}, state {row % ocp.n_states} has a NaN or infinite "
            "derivative (check the model's expressions)"
        )
    where = "at the equilibrium"
    if ocp.moving:
        flow = ca.Function("flow", [x], [ocp.dynamics(x, [p(x) for p in policies])])
        drift = np.asarray(flow(ocp.equilibrium()), dtype=np.float64).ravel()
        a, why = _tracking_error(ocp, a, drift, which)
        if why is not None:
            return False, why
        where = "in tracking-error coordinates at x_0(0) (the leader's own modes excluded)"
    if ocp.consensus_subspace:
        t_c = np.kron(np.ones((ocp.n_agents, 1)) / np.sqrt(ocp.n_agents), np.eye(ocp.n_states))
        w = sla.null_space(t_c.T)
        leak = float(np.linalg.norm(w.T @ a @ t_c, 2) / (1.0 + np.linalg.norm(a, 2)))
        if leak <= INVARIANCE_TOLERANCE:
            a = w.T @ a @ w
            where = "on the disagreement subspace (the consensus subspace is invariant)"
        else:
            where = (
                f"on the full state (the consensus subspace is not invariant under it: "
                f"relative leak {leak:.3g})"
            )
    return _hurwitz(a, where, which, ocp.kind)


def _hurwitz(a: FloatArray, where: str, which: str, what: str = "network") -> tuple[bool, str]:
    """Whether the linearised closed loop ``a`` is Hurwitz, with the sentence that says so."""
    eig = np.linalg.eigvals(a) if a.size else np.zeros(0)
    worst = float(eig.real.max(initial=-np.inf))
    if worst >= 0:
        return False, (
            f"the {which} policy does not stabilise the {what}: its closed loop, "
            f"linearised {where}, has an eigenvalue with real part {worst:.4g} >= 0"
        )
    return True, f"linearised closed loop Hurwitz {where} (spectral abscissa {worst:.4g})"


def default_game_policies(
    ocp: OptimalControlProblem, residuals: Residuals
) -> tuple[list[ca.Function] | None, str]:
    """An admissible initial policy of a game's players when the file gives none:
    ``u_k = -c g_k(x)^T x`` for c = 0.5, 1, 2, 4, 8, 16, the first whose linearised closed
    loop is Hurwitz at the origin."""
    x = residuals.x
    reason = "no candidate tried"
    for c in (0.5, 1.0, 2.0, 4.0, 8.0, 16.0):
        policies = [
            ca.Function(f"u{k}", [x], [-c * ocp.input_matrix(k, x).T @ x])
            for k in range(ocp.n_agents)
        ]
        ok, reason = admissibility(ocp, residuals, policies)
        if ok:
            return policies, f"u_k = -{c:g} g_k(x)^T x: {reason}"
    return None, f"no admissible feedback u_k = -c g_k(x)^T x found (last: {reason}); give `policy`"


def default_policies(
    ocp: NetworkOCP, residuals: Residuals | None = None
) -> tuple[list[ca.Function] | None, str]:
    """An admissible initial joint policy when the problem gives none, or the reason why not.

    Tries the neighbourhood consensus feedback ``u_i = -c g_i(x_i)^T (sum_{j in N_i}
    (x_i - x_j) + b_i0 (x_i - x_0))`` for c = 0.5, 1, 2, 4, 8, 16 and returns the first whose
    linearised closed loop is Hurwitz (see :func:`admissibility`).
    """
    x = ca.SX.sym("X", ocp.state_size) if residuals is None else residuals.x
    res = residuals
    reason = "no candidate tried"
    for c in (0.5, 1.0, 2.0, 4.0, 8.0, 16.0):
        policies = []
        for i, agent in enumerate(ocp.agents):
            xi = ocp.agent_state(x, i)
            error: Any = ca.DM.zeros(ocp.n_states)
            for j in ocp.neighbours(i):
                error = error + xi - ocp.agent_state(x, j)
            if ocp.pinning[i] > 0:
                error = error + ocp.pinning[i] * (xi - ocp.leader_state(x))
            _, g = agent.casadi_functions()
            policies.append(ca.Function(f"u{i}", [x], [-c * g(xi).T @ error]))
        if res is None:
            from optcoord.optimal.bases import make_basis

            res = Residuals(
                ocp,
                [
                    make_basis(
                        "report", i, ocp.neighbours(i), ocp.n_states, pinned=float(ocp.pinning[i])
                    )
                    for i in range(ocp.n_agents)
                ],
            )
        ok, reason = admissibility(ocp, res, policies)
        if ok:
            return policies, f"consensus feedback with gain {c:g}: {reason}"
    return None, f"no admissible consensus feedback found (last: {reason}); give `policy`"
