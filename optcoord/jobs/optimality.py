"""The job behind ``optcoord optimality``: policy iteration, then every iterate compared with
the references (docs/optimality.md)."""

from __future__ import annotations

from typing import Any

import numpy as np

from optcoord.errors import SpecError
from optcoord.jobs.pi import run_pi
from optcoord.model.problem import MultiagentProblem
from optcoord.optimal.lq_oracles import linear_network
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.policy_iteration import PIResult

__all__ = ["run_optimality"]


def run_optimality(
    problem: MultiagentProblem,
    *,
    method: str = "model",
    basis: str = "quadratic",
    progress: Any = None,
) -> tuple[PIResult, Any, NetworkOCP, np.ndarray]:
    """Policy iteration, then every iterate compared with the references of
    :mod:`verify.optimality` from the problem's initial states."""
    from verify.optimality import compare_iterates

    if problem.initial is None:
        raise SpecError(problem.source, "agents", "the optimality report needs `initial` states")
    result, _ = run_pi(problem, method=method, basis=basis)
    ocp = NetworkOCP.from_problem(problem)
    x0 = np.asarray(problem.initial, dtype=np.float64).ravel()
    iterates = [rec.theta for rec in result.history]
    comparison = None
    if iterates:
        comparison = compare_iterates(
            ocp, result.bases, iterates, [x0], lq=linear_network(ocp), progress=progress
        )
    return result, comparison, ocp, x0
