"""The references an optimality check compares iterates with, and the problem as plain data.

For each iterate l of policy iteration, agent i and initial state x0:

* the best response of agent i with the others at their policies
  ``u_j = -1/2 R_j^{-1} g_j^T dV_{j,l}/dx_j``, by direct collocation
  (:mod:`optcoord.optimal.collocation`, IPOPT; one parametric NLP per agent, built once for all
  iterates; a failed solve is a status and a NaN cost, never a number);
* in the LQ case, the Riccati best response and the coupled-Riccati Nash value
  (:mod:`optcoord.optimal.lq_oracles`).

:func:`problem_data` and :func:`basis_data` write the problem and the bases as plain numbers
and strings, the only form :func:`verify.optimality.compare_iterates` accepts: the checker
evaluates the dynamics, the costs, the policies and the actual closed-loop costs with its own
code.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.optimal.bases import Basis
from optcoord.optimal.collocation import CollocationBestResponse, CollocationSettings
from optcoord.optimal.game_ocp import AnyOCP, GameOCP
from optcoord.optimal.lq_games import LQGame, stabilizing_start
from optcoord.optimal.lq_oracles import (
    LQNetwork,
    best_response,
    consensus_start,
    nash_equilibrium,
)
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.residuals import Residuals

__all__ = ["basis_data", "problem_data", "reference_rows"]

FloatArray = NDArray[np.float64]


def problem_data(ocp: AnyOCP) -> dict[str, Any]:
    """The problem as plain data: ``network_data``, or for a game ``game_data``."""
    return game_data(ocp) if isinstance(ocp, GameOCP) else network_data(ocp)


def game_data(ocp: GameOCP) -> dict[str, Any]:
    """A shared-state game as plain data: ``game`` with ``state``, ``f``, ``params`` and
    ``players`` (each ``g`` strings, ``q`` (n, n), ``r`` the list of R_kj)."""
    game = ocp.game
    return {
        "game": {
            "state": list(game.state),
            "f": [e.text for e in game.f],
            "params": {k: float(v) for k, v in game.params.items()},
            "players": [
                {
                    "g": [[e.text for e in row] for row in p.g],
                    "q": np.asarray(p.q, dtype=np.float64),
                    "r": [np.asarray(w, dtype=np.float64) for w in p.r],
                }
                for p in game.players
            ],
        }
    }


def network_data(ocp: NetworkOCP) -> dict[str, Any]:
    """The problem of report (22) as plain data (lists, arrays, expression strings).

    Keys: ``agents`` (per agent ``state``, ``input``, ``f``, ``g`` as strings and ``params``),
    ``links`` (N, N) 0/1, ``q`` (N, N, n, n) with zeros where there is no link, ``r`` (N, m, m)
    as a list, ``pinning`` (N,), ``leader`` (n,), ``q_leader`` (n, n), ``form`` (``report`` or
    ``graphical_game``), ``q_agent`` (N, n, n; the graphical game's Q_i, else empty) and
    ``r_cross`` (a list of ``[i, j, R_ij]``) and, with leader dynamics, ``leader_model``
    (``state`` names and ``f`` strings; ``leader`` is then x_0(0) and the leader's state the
    last block of X).
    """
    n_agents, n = ocp.n_agents, ocp.n_states
    q = np.zeros((n_agents, n_agents, n, n))
    for (i, j), weight in ocp.q.items():
        q[i, j] = weight
    return {
        "agents": [
            {
                "state": list(a.state),
                "input": list(a.inputs),
                "f": [e.text for e in a.f],
                "g": [[e.text for e in row] for row in a.g],
                "params": {k: float(v) for k, v in a.params.items()},
            }
            for a in ocp.agents
        ],
        "links": ocp.links.astype(int),
        "q": q,
        "r": [np.asarray(r, dtype=np.float64) for r in ocp.r],
        "pinning": np.asarray(ocp.pinning, dtype=np.float64),
        "leader": np.asarray(ocp.leader, dtype=np.float64),
        "q_leader": np.asarray(ocp.q_leader, dtype=np.float64),
        "form": ocp.form,
        "q_agent": [np.asarray(w, dtype=np.float64) for w in ocp.q_agent],
        "r_cross": [[i, j, np.asarray(w, dtype=np.float64)] for (i, j), w in ocp.r_cross.items()],
        "leader_model": (
            None
            if ocp.leader_model is None
            else {
                "state": list(ocp.leader_model.state),
                "f": [e.text for e in ocp.leader_model.f],
                "params": {k: float(v) for k, v in ocp.leader_model.params.items()},
            }
        ),
    }


def basis_data(bases: Sequence[Basis]) -> list[dict[str, Any]]:
    """Each basis as its ``variables`` ([name, agent, state index]; agent -1 the leader) and its
    ``functions`` (sympy-parsable strings), the pi.json form."""
    return [{"variables": [list(v) for v in b.variables], "functions": b.strings()} for b in bases]


def reference_rows(
    ocp: AnyOCP,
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
    nash = _nash(lq) if lq is not None else None
    rows: list[dict[str, Any]] = []
    for l, thetas in enumerate(iterates):
        weights = [np.asarray(t, dtype=np.float64).ravel() for t in thetas]
        flat = np.concatenate(weights)
        riccati = _riccati(lq, residuals, weights) if lq is not None else None
        for i in range(ocp.n_agents):
            for s, x0 in enumerate(x0s):
                br = solvers[i].solve(x0, parameters=flat)
                p = riccati[i] if riccati is not None else None
                z0 = lq.coordinates(x0) if isinstance(lq, LQNetwork) else x0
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
    ocp: AnyOCP, residuals: Residuals, *, settings: CollocationSettings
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


def _riccati(
    lq: LQNetwork | LQGame, residuals: Residuals, weights: Sequence[FloatArray]
) -> list[FloatArray | None]:
    """Each agent's Riccati best response to the others' policies linearised at the
    equilibrium (every agent at the leader, or at the origin): u_j = -K_j z."""
    x = residuals.x
    rest, size = np.zeros(x.shape[0]), x.shape[0]
    if isinstance(lq, LQNetwork):
        size = lq.n_agents * lq.n_states
        if lq.pinned:  # every agent (and a moving leader) at x_0(0)
            rest = np.tile(lq.leader, x.shape[0] // lq.n_states)
    gains = [
        -np.asarray(
            ca.Function("K", [x], [ca.jacobian(residuals.minimizer(j)(x, ca.DM(w)), x)])(rest)
        )
        for j, w in enumerate(weights)
    ]
    # a moving leader's columns: an error feedback u = -K (x - 1 kron x_0) puts -K (1 kron I)
    # there, so the game's gain on the tracking errors is the agents' columns
    gains = [k[:, :size] for k in gains]
    out: list[FloatArray | None] = []
    for i in range(len(weights)):
        result = best_response(lq, i, gains)
        out.append(result.p if result.success else None)
    return out


def _nash(lq: LQNetwork | LQGame) -> tuple[FloatArray, ...] | None:
    start = consensus_start(lq) if isinstance(lq, LQNetwork) else stabilizing_start(lq)
    result = nash_equilibrium(lq, start)
    return result.values if result.success else None
