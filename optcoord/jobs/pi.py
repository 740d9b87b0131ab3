"""The policy-iteration job behind ``optcoord pi``: problem -> PI -> pi.json and plots.

``pi.json`` (docs/pi-json.md) holds at least ``status``, ``iterations``, ``agents`` (per agent
``variables`` as ``[name, agent_index, state_index]`` (agent -1: the leader), ``basis`` as
sympy-parsable strings in those names, ``theta`` in the same order) and ``history`` (per
iteration: the change and, per agent, theta, rank and condition number of Xi^T Xi, residual
norm, values on the probe states).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from optcoord.errors import SpecError
from optcoord.io.figures import figure_png, plot_weights
from optcoord.io.pi_json import pi_summary, write_pi_json
from optcoord.jobs.families import PIPlan, ProblemFile, family
from optcoord.optimal.model_based.pi_settings import PISettings
from optcoord.optimal.model_based.policy_iteration import PIResult, policy_iteration

__all__ = [
    "prepare_pi",
    "run_pi",
    "write_pi",
]


LOCAL_HINT = (
    "; every basis sees only its agent's neighbourhood, and on a directed ring or with chords "
    "the values depend on every agent: try --information full (each basis over every agent)"
)
"""Appended to an inaccurate evaluation's message when the bases are local."""


def prepare_pi(
    problem: ProblemFile, *, basis: str = "quadratic", information: str = "neighbours"
) -> PIPlan:
    """Validate and build what policy iteration needs, before iterating: the problem's OCP, one
    value basis per agent (player; over its neighbourhood, or with ``information`` ``full``
    over every agent) and the initial policies (the file's, or a default one checked
    admissible; ``policies`` is None with the reason in ``origin`` when none is)."""
    if information not in ("neighbours", "full"):
        raise SpecError("options", "information", "expected neighbours or full")
    return family(problem).prepare_pi(problem, basis, information)


def run_pi(
    problem: ProblemFile,
    *,
    method: str = "model",
    basis: str = "quadratic",
    settings: PISettings | None = None,
    on_iteration: Callable[[int, float], None] | None = None,
    plan: PIPlan | None = None,
) -> tuple[PIResult, str]:
    """Policy iteration on a problem file's agents, network, costs and leader - or on a
    ``[game]`` file's players (the coupled HJ equations).

    Returns the result and a sentence on where the initial policy came from;
    ``on_iteration(l, change)`` is called after each iteration (a progress bar).  ``plan`` is
    :func:`prepare_pi`'s for this problem and basis, when already made.
    """
    plan = plan or prepare_pi(problem, basis=basis)
    if plan.policies is None:
        result = PIResult("not_admissible", False, plan.origin, (), 0, (), plan.bases)
        return result, plan.origin
    s = settings or PISettings(method=method)
    result = policy_iteration(
        plan.ocp, list(plan.bases), plan.policies, settings=s, progress=on_iteration
    )
    if result.status == "evaluation_inaccurate" and not plan.ocp.shared_state:
        everyone = set(range(plan.ocp.n_agents))
        local = any({a for _, a, _ in b.variables if a >= 0} != everyone for b in plan.bases)
        if local and plan.ocp.n_agents > 2:
            result = replace(result, message=result.message + LOCAL_HINT)
    return result, plan.origin


def plot_convergence(result: PIResult) -> Figure:
    """theta per agent over the iterations, and the change on a log scale."""
    fig = Figure(figsize=(7.0, 5.0))
    ax_theta, ax_change = fig.subplots(2, 1, sharex=True)
    iters = np.arange(1, len(result.history) + 1)
    plot_weights(ax_theta, [rec.theta for rec in result.history])
    ax_change.semilogy(iters, [max(rec.change, 1e-300) for rec in result.history], marker="o")
    ax_change.set_ylabel("max ||theta_{l+1} - theta_l||^2")
    ax_change.set_xlabel("iteration")
    fig.suptitle(f"policy iteration: {result.status}", fontsize=10)
    fig.tight_layout()
    return fig


def write_pi(
    out_dir: str | Path, result: PIResult, *, method: str, origin: str, players: bool = False
) -> dict[str, Any]:
    """Write pi.json and convergence.png, whole or not at all (``players``: a game's)."""
    document = pi_summary(result, method=method, origin=origin, players=players)
    plot = {"convergence.png": figure_png(plot_convergence(result))} if result.history else {}
    write_pi_json(out_dir, document, plot)
    return document
