"""The references an optimality check compares iterates with, and the problem as plain data.

For each iterate l of policy iteration, agent i and initial state x0:

* the best response of agent i with the others at their policies
  ``u_j = -1/2 R_j^{-1} g_j^T dV_{j,l}/dx_j``, by direct collocation
  (:mod:`optcoord.optimal.oracles.collocation`, IPOPT; one parametric NLP per agent, built once for
  all iterates; a failed solve is a status and a NaN cost, never a number);
* in the LQ case, the Riccati best response and the coupled-Riccati Nash value
  (:mod:`optcoord.optimal.oracles.lq_oracles`).

:func:`problem_data` and :func:`basis_data` write the problem and the bases as plain numbers
and strings, the only form :func:`verify.optimality.compare_iterates` accepts: the checker
evaluates the dynamics, the costs, the policies and the actual closed-loop costs with its own
code.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.optimal.bases import Basis
from optcoord.optimal.games.lq_games import LQGame, stabilizing_start
from optcoord.optimal.ocp import OptimalControlProblem
from optcoord.optimal.oracles.collocation import CollocationBestResponse, CollocationSettings
from optcoord.optimal.oracles.lq_oracles import (
    LQNetwork,
    best_response,
    nash_equilibrium,
)
from optcoord.optimal.residuals import Residuals

__all__ = ["basis_data", "problem_data", "reference_rows"]

FloatArray = NDArray[np.float64]


def problem_data(ocp: OptimalControlProblem) -> dict[str, Any]:
    """The problem as plain data (:meth:`~optcoord.optimal.ocp.OptimalControlProblem.to_data`):
    a network's agents, links, costs and leader, or a game's state, f and players."""
    return ocp.to_data()


def basis_data(bases: Sequence[Basis]) -> list[dict[str, Any]]:
    """Each basis as its ``variables`` ([name, agent, state index]; agent -1 the leader) and its
    ``functions`` (sympy-parsable strings), the pi.json form."""
    return [{"variables": [list(v) for v in b.variables], "functions": b.strings()} for b in bases]


def reference_rows(
    ocp: OptimalControlProblem,
    bases: Sequence[Basis],
    iterates: Sequence[Sequence[ArrayLike]],
    initial_states: ArrayLike,
    *,
    collocation: CollocationSettings | None = None,
    lq: LQNetwork | LQGame | None = None,
    progress: Any = None,
) -> list[dict[str, Any]]:
    """One row per (iterate, agent, initial state), in that nesting order.

    Each row holds ``iterate`` (its position in ``iterates``), ``agent``, ``state``,
    ``best_response`` (NaN unless IPOPT reports ``Solve_Succeeded``), ``status``,
    ``best_response_tail`` (the running cost left at the end of the collocation horizon), and
    ``riccati_best_response`` and ``nash_value`` (None unless ``lq`` is given and the oracle
    succeeded).
    """
    x0s = np.atleast_2d(np.asarray(initial_states, dtype=np.float64))
    residuals = Residuals(ocp, bases)
    solvers = _parametric_solvers(ocp, residuals, settings=collocation or CollocationSettings())
    all_weights = [[np.asarray(t, dtype=np.float64).ravel() for t in thetas] for thetas in iterates]
    gains = [_policy_gains(lq, residuals, w) for w in all_weights] if lq is not None else []
    nash = _nash(lq, gains[::-1]) if lq is not None else None
    rows: list[dict[str, Any]] = []
    for l, weights in enumerate(all_weights):
        flat = np.concatenate(weights)
        riccati = _riccati(lq, gains[l]) if lq is not None else None
        for i in range(ocp.n_agents):
            for s, x0 in enumerate(x0s):
                br = solvers[i].solve(x0, parameters=flat)
                p = riccati[i] if riccati is not None else None
                z0 = lq.coordinates(x0) if lq is not None else x0
                rows.append(
                    {
                        "iterate": l,
                        "agent": i,
                        "state": s,
                        "best_response": br.cost if br.success else float("nan"),
                        "status": br.status,
                        "best_response_tail": float(br.final_running_cost),
                        "riccati_best_response": float(z0 @ p @ z0) if p is not None else None,
                        "nash_value": float(z0 @ nash[i] @ z0) if nash is not None else None,
                    }
                )
        if progress is not None:
            progress(l + 1, len(iterates))
    return rows


def _parametric_solvers(
    ocp: OptimalControlProblem, residuals: Residuals, *, settings: CollocationSettings
) -> list[CollocationBestResponse]:
    """One best-response NLP per agent with every agent's weights as a parameter, built once
    for all iterates (the policies are -1/2 R_j^{-1} g_j^T dPhi_j/dx_j theta_j)."""
    sizes = [b.size for b in residuals.bases]
    p = ca.SX.sym("P", sum(sizes))
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    x = residuals.x
    policies = [
        ca.Function(f"u{j}", [x, p], [residuals.minimizer(j)(x, p[offsets[j] : offsets[j + 1]])])
        for j in range(ocp.n_agents)
    ]
    return [
        CollocationBestResponse(
            ocp, i, policies, settings=settings, policy_parameters=int(p.shape[0])
        )
        for i in range(ocp.n_agents)
    ]


def _policy_gains(
    lq: LQNetwork | LQGame, residuals: Residuals, weights: Sequence[FloatArray]
) -> list[FloatArray]:
    """The agents' policies ``u_j = -1/2 R_j^{-1} g_j^T dV_j/dx`` of the weights, linearised at
    the equilibrium (every agent at the leader, or at the origin): u_j = -K_j z."""
    x = residuals.x
    rest, size = lq.rest_point(x.shape[0]), lq.width
    gains = [
        -np.asarray(
            ca.Function("K", [x], [ca.jacobian(residuals.minimizer(j)(x, ca.DM(w)), x)])(rest)
        )
        for j, w in enumerate(weights)
    ]
    # a moving leader's columns: an error feedback u = -K (x - 1 kron x_0) puts -K (1 kron I)
    # there, so the game's gain on the tracking errors is the agents' columns
    return [k[:, :size] for k in gains]


def _riccati(lq: LQNetwork | LQGame, gains: Sequence[FloatArray]) -> list[FloatArray | None]:
    """Each agent's Riccati best response to the others' linearised policies ``gains``."""
    out: list[FloatArray | None] = []
    for i in range(len(gains)):
        result = best_response(lq, i, list(gains))
        out.append(result.p if result.success else None)
    return out


def _nash(
    lq: LQNetwork | LQGame, policies: Sequence[Sequence[FloatArray]]
) -> tuple[FloatArray, ...] | None:
    """The coupled-Riccati Nash values, from the first start that converges: the form's own
    start (the consensus feedback of a network, the joint LQR of a game), then the linearised
    policies of the iterates (admissible, last first), then the joint LQR of all inputs (which
    stabilises whenever the network is stabilisable); None when none does."""

    def starts() -> Iterator[Sequence[FloatArray]]:
        yield lq.start_gains()
        yield from policies
        try:
            yield stabilizing_start(lq)
        except (ValueError, np.linalg.LinAlgError, ArithmeticError):
            return  # not stabilisable by all inputs together: no start left

    for start in starts():
        result = nash_equilibrium(lq, list(start))
        if result.success:
            return result.values
    return None
