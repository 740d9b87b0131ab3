"""The policy-iteration job behind ``optcoord pi``: problem -> PI -> pi.json and plots.

``pi.json`` (docs/pi-json.md) holds at least ``status``, ``iterations``, ``agents`` (per agent
``variables`` as ``[name, agent_index, state_index]`` (agent -1: the leader), ``basis`` as
sympy-parsable strings in those names, ``theta`` in the same order) and ``history`` (per
iteration: the change and, per agent, theta, rank and condition number of Xi^T Xi, residual
norm, values on the probe states).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from matplotlib.figure import Figure

from optcoord import limits
from optcoord.errors import SpecError
from optcoord.io.figures import figure_png
from optcoord.io.staged_output import staged_directory, write_json
from optcoord.model.game import GameProblem
from optcoord.model.problem import MultiagentProblem
from optcoord.optimal.admissibility import default_policies
from optcoord.optimal.bases import BASES, Basis, make_basis
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.pi_settings import PISettings
from optcoord.optimal.policy_iteration import PIResult, policy_iteration

__all__ = [
    "PIPlan",
    "agent_entry",
    "as_players",
    "initial_policies",
    "pi_summary",
    "prepare_pi",
    "run_pi",
    "value_bases",
    "write_pi",
]


@dataclass(frozen=True)
class PIPlan:
    """What :func:`prepare_pi` validated and built: the problem's OCP, bases and policies."""

    ocp: NetworkOCP
    bases: tuple[Any, ...]
    policies: Any
    origin: str


def prepare_pi(problem: MultiagentProblem, *, basis: str = "quadratic") -> PIPlan:
    """Validate and build what policy iteration needs, before iterating: the network OCP
    (agents, costs, leader), one value basis per agent and the initial policies (the file's,
    or a default one checked admissible; ``policies`` is None with the reason in ``origin``
    when none is)."""
    if basis not in BASES:
        raise SpecError(problem.source, "--basis", f"expected one of {', '.join(BASES)}")
    limits.require("dense_agents", problem.n_agents, "agents for policy iteration")
    problem.require_models("policy iteration from the model (without --data)")
    ocp = NetworkOCP.from_problem(problem)
    policies, origin = initial_policies(problem, ocp)
    return PIPlan(ocp, value_bases(ocp, basis), policies, origin)


def value_bases(ocp: NetworkOCP, basis: str) -> tuple[Basis, ...]:
    """One value basis of the named kind per agent, over its neighbourhood and, in a network
    with a leader, its difference to the leader (pinned or not: see ``make_basis``)."""
    led = bool(ocp.pinning.any())
    return tuple(
        make_basis(
            basis, i, ocp.neighbours(i), ocp.n_states, pinned=float(ocp.pinning[i]), leader=led
        )
        for i in range(ocp.n_agents)
    )


def initial_policies(
    problem: MultiagentProblem, ocp: NetworkOCP
) -> tuple[list[ca.Function] | None, str]:
    """The file's `policy`, else the default admissible consensus feedback (it needs f and g);
    ``None`` with the reason when there is none."""
    policies = ocp.policy_functions(problem)
    if policies is not None:
        return policies, "the problem file's `policy`"
    return default_policies(ocp)


def run_pi(
    problem: MultiagentProblem | GameProblem,
    *,
    method: str = "model",
    basis: str = "quadratic",
    settings: PISettings | None = None,
    on_iteration: Callable[[int, float], None] | None = None,
    plan: PIPlan | None = None,
) -> tuple[PIResult, str]:
    """Policy iteration on a problem file's agents, network, costs and leader - or on a
    ``[game]`` file's players (:func:`optcoord.jobs.game.run_game_pi`).

    Returns the result and a sentence on where the initial policy came from;
    ``on_iteration(l, change)`` is called after each iteration (a progress bar).  ``plan`` is
    :func:`prepare_pi`'s for this problem and basis, when already made.
    """
    if isinstance(problem, GameProblem):
        from optcoord.jobs.game import run_game_pi

        return run_game_pi(problem, method=method, basis=basis, on_iteration=on_iteration)
    plan = plan or prepare_pi(problem, basis=basis)
    if plan.policies is None:
        result = PIResult("not_admissible", False, plan.origin, (), 0, (), plan.bases)
        return result, plan.origin
    s = settings or PISettings(method=method)
    result = policy_iteration(
        plan.ocp, list(plan.bases), plan.policies, settings=s, progress=on_iteration
    )
    return result, plan.origin


def pi_summary(
    result: PIResult, *, method: str, origin: str, players: bool = False
) -> dict[str, Any]:
    """The pi.json contract; a game's lists ``players`` (each with ``player``) in place of
    ``agents``."""
    summary = _summary(result, method=method, origin=origin)
    return as_players(summary) if players else summary


def as_players(summary: dict[str, Any]) -> dict[str, Any]:
    """A pi.json of a ``[game]`` file: ``problem`` is ``"game"`` and ``players`` (each with
    ``player``) replaces ``agents`` (docs/pi-json.md)."""
    agents = summary.pop("agents")
    return {
        **summary,
        "problem": "game",
        "players": [
            {"player": a["agent"], **{k: v for k, v in a.items() if k != "agent"}} for a in agents
        ],
    }


def agent_entry(basis: Basis, theta: Any) -> dict[str, Any]:
    """One agent's block of ``pi.json`` (docs/pi-json.md): its basis (variables as
    ``[name, agent_index, state_index]``, functions as sympy-parsable strings) and its weights
    (None when it has none); the learning jobs add their own keys to it."""
    return {
        "agent": basis.agent,
        "basis_name": basis.name,
        "variables": [list(v) for v in basis.variables],
        "basis": basis.strings(),
        "theta": None if theta is None else np.asarray(theta).tolist(),
    }


def _summary(result: PIResult, *, method: str, origin: str) -> dict[str, Any]:
    return {
        "status": result.status,
        "success": result.success,
        "message": result.message,
        "method": method,
        "initial_policy": origin,
        "iterations": result.iterations,
        "monotone": result.monotone,
        "agents": [
            agent_entry(b, result.theta[i] if i < len(result.theta) else None)
            for i, b in enumerate(result.bases)
        ],
        "history": [
            {
                "iteration": k + 1,
                "change": rec.change,
                "agents": [
                    {
                        "theta": rec.theta[i],
                        "rank": rec.rank[i],
                        "condition": rec.condition[i],
                        "residual_norm": rec.residual_norm[i],
                        "relative_residual": rec.relative_residual[i],
                        "fixed_point_error": rec.fixed_point_error[i],
                        "probe_values": rec.probe_values[i],
                    }
                    for i in range(len(rec.theta))
                ],
            }
            for k, rec in enumerate(result.history)
        ],
    }


def plot_convergence(result: PIResult) -> Figure:
    """theta per agent over the iterations, and the change on a log scale."""
    fig = Figure(figsize=(7.0, 5.0))
    ax_theta, ax_change = fig.subplots(2, 1, sharex=True)
    iters = np.arange(1, len(result.history) + 1)
    for i in range(len(result.bases)):
        values = np.array([rec.theta[i] for rec in result.history])
        for k in range(values.shape[1] if values.size else 0):
            ax_theta.plot(
                iters,
                values[:, k],
                marker="o",
                markersize=3,
                label=f"theta[{i}][{k}]" if values.shape[1] * len(result.bases) <= 12 else None,
            )
    ax_theta.set_ylabel("weights")
    if ax_theta.get_legend_handles_labels()[0]:
        ax_theta.legend(fontsize=6, ncol=3)
    ax_change.semilogy(iters, [max(rec.change, 1e-300) for rec in result.history], marker="o")
    ax_change.set_ylabel("max ||theta_{l+1} - theta_l||^2")
    ax_change.set_xlabel("iteration")
    ax_theta.set_title(f"policy iteration: {result.status}", fontsize=10)
    fig.tight_layout()
    return fig


def write_pi(
    out_dir: str | Path, result: PIResult, *, method: str, origin: str, players: bool = False
) -> dict[str, Any]:
    """Write pi.json and convergence.png, whole or not at all (``players``: a game's)."""
    summary = pi_summary(result, method=method, origin=origin, players=players)
    with staged_directory(out_dir) as stage:
        write_json(stage / "pi.json", summary)
        if result.history:
            (stage / "convergence.png").write_bytes(figure_png(plot_convergence(result)))
    return summary
