"""The job behind ``optcoord check gains``: re-check a run directory written by anyone."""

from __future__ import annotations

import numpy as np

from optcoord.io.run_directory import RunData
from optcoord.jobs.synth_gains import instant_matrices, verify_trajectory
from optcoord.model.problem import MultiagentProblem
from verify.verdict import Verdict

__all__ = ["check_run"]


def check_run(
    problem: MultiagentProblem, data: RunData, *, theorem: int | None = None
) -> tuple[Verdict, Verdict]:
    """Re-check a run directory written by anyone against the problem's network."""
    chosen = theorem or int(data.info.get("theorem", problem.gains.get("theorem", 1)))
    net = problem.network
    index = np.asarray([net.index_at_time(float(t)) for t in data.switch_times], dtype=np.intp)
    return verify_trajectory(
        net,
        data.t,
        data.x,
        data.switch_times,
        instant_matrices(problem, index),
        data.alpha,
        theorem=chosen,
    )
