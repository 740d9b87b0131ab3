"""The job behind ``optcoord check gains``: re-derive a run directory written by anyone.

Three independent verdicts: the run is a solution of the closed loop under its own gains, on
the problem's schedule and from its initial states
(:func:`verify.run_consistency.check_run_consistency`); the gains satisfy the theorem's
inequalities at every instant (:func:`verify.gain_conditions.check_gain_conditions`); the
Lyapunov decrease and contraction hold (:func:`verify.lyapunov.check_sign_consensus_lyapunov`).
The gains and the states are only trusted once the first verdict holds.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from optcoord.consensus.bounds import THEOREMS
from optcoord.errors import SpecError
from optcoord.io.run_directory import RunData, read_run
from optcoord.jobs.contract import Outcome, VerdictOnlyJob
from optcoord.jobs.synth_gains import (
    choose_theorem,
    instant_matrices,
    run_consistency,
    verify_trajectory,
)
from optcoord.model.problem import MultiagentProblem
from verify.verdict import Verdict

__all__ = ["CheckGainsJob", "CheckGainsPlan", "check_run", "run_theorem"]


def run_theorem(problem: MultiagentProblem, data: RunData, theorem: int | None) -> int:
    """The theorem to check: ``theorem`` if given, else ``run.json``'s, else the problem's
    (:func:`~optcoord.jobs.synth_gains.choose_theorem`: 2 on a network with delays).

    Raises
    ------
    SpecError
        When ``run.json`` names anything but the integer 1 or 2, or Theorem 1 is asked for on a
        network with delays.
    """
    if theorem is not None or "theorem" not in data.info:
        return choose_theorem(problem, theorem)
    value: Any = data.info["theorem"]
    if isinstance(value, bool) or not isinstance(value, int) or value not in THEOREMS:
        raise SpecError(
            data.info_path, "theorem", f"expected 1 or 2 (the theorem checked), got {value!r}"
        )
    if value == 1:
        return choose_theorem(problem, 1)  # refused on a network with delays
    return value


def check_run(
    problem: MultiagentProblem, data: RunData, *, theorem: int | None = None
) -> tuple[Verdict, Verdict, Verdict]:
    """(consistency, gain conditions, Lyapunov) of a run directory against the problem."""
    chosen = run_theorem(problem, data, theorem)
    net = problem.network
    consistency = run_consistency(problem, data.t, data.x, data.switch_times, data.alpha)
    index = np.asarray([net.index_at_time(float(t)) for t in data.switch_times], dtype=np.intp)
    gains, lyapunov = verify_trajectory(
        net,
        data.t,
        data.x,
        data.switch_times,
        instant_matrices(problem, index),
        data.alpha,
        theorem=chosen,
    )
    return consistency, gains, lyapunov


@dataclass(frozen=True)
class CheckGainsPlan:
    """A problem, the run directory read and validated against it, and the theorem asked."""

    problem: MultiagentProblem
    data: RunData
    theorem: int | None


class CheckGainsJob(VerdictOnlyJob):
    """``check gains``: options ``run_dir`` (read and validated in ``prepare``) and
    ``theorem``; ``holds`` when all three verdicts hold; nothing is written."""

    name = "check_gains"

    def prepare(self, problem: MultiagentProblem, options: Mapping[str, Any]) -> CheckGainsPlan:
        data = read_run(options["run_dir"], problem.n_agents)
        return CheckGainsPlan(problem, data, options.get("theorem"))

    def run(self, plan: CheckGainsPlan, *, show_progress: bool = False) -> Outcome:
        consistency, gains, lyapunov = check_run(plan.problem, plan.data, theorem=plan.theorem)
        holds = bool(consistency.holds and gains.holds and lyapunov.holds)
        verdicts = {"consistency": consistency, "gain_conditions": gains, "lyapunov": lyapunov}
        failing = [v.message for v in verdicts.values() if not v.holds]
        return Outcome(
            job=self.name,
            status="holds" if holds else "fails",
            success=True,
            message=failing[0] if failing else consistency.message,
            holds=holds,
            verdicts=verdicts,
            result=None,
        )

    def lines(self, outcome: Outcome, *, as_json: bool = False) -> list[str]:
        if as_json:
            document = {"holds": outcome.holds} | {
                k: v.to_dict() for k, v in outcome.verdicts.items()
            }
            return [json.dumps(document, indent=2)]
        return [
            ("HOLDS: " if v.holds else "VIOLATED: ") + f"{v.condition}: {v.message}"
            for v in outcome.verdicts.values()
        ]
