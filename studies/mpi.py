"""Report Sec. 5.1.3: policy iteration on the ring S with the report's bases and richer ones,
each iterate compared with the references in an optimality report.

* ``mpi_linear`` (Figures 6-9): three single integrators, Q_ij = 1, R_i = 0.25,
  x(0) = (0.5, 0.2, 0.3); the report's single-node bases, a neighbourhood polynomial and the
  full-information quadratic bases.
* ``mpi_nonlinear`` (Figures 10-13): the three nonlinear agents; the report's bases and the
  neighbourhood polynomial.

Each runs the ``optimality`` job (:data:`optcoord.jobs.registry.JOBS`) on the shipped problem
file, as ``optcoord optimality`` does, once per basis::

    python -m studies mpi_linear --out out/mpi_linear [--quick]
    python -m studies mpi_nonlinear --out out/mpi_nonlinear [--quick]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from optcoord.io.staged_output import staged_directory
from studies._common import Claim, write_study

__all__ = ["run_linear", "run_nonlinear"]

FIGURES = {"report_mpi_ring.toml": "6-9", "report_mpi_nonlinear.toml": "10-13"}
"""The report's figures of each example."""


def run_linear(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """Writes one report per basis (``report/``, ``polynomial/``,
    ``quadratic_full_information/``) and ``summary.json`` with the final gap per agent."""
    return optimality_study(out_dir, "report_mpi_ring.toml", quick=quick, full_information=True)


def run_nonlinear(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """One report per basis (``report/``, ``polynomial/``) and ``summary.json``."""
    return optimality_study(
        out_dir, "report_mpi_nonlinear.toml", quick=quick, full_information=False
    )


def optimality_study(
    out_dir: str | Path, example: str, *, quick: bool, full_information: bool
) -> dict[str, Any]:
    """The optimality job on a shipped example with several bases, a report each."""
    from optcoord.io.examples import example_path
    from optcoord.io.problem_file import load_problem

    problem = load_problem(example_path(example))
    x0 = np.asarray(problem.initial, dtype=np.float64).ravel()
    summary: dict[str, Any] = {"example": example, "x0": x0, "cases": {}}
    claims: list[Claim] = []
    cases = {"report": ("report", "neighbours"), "polynomial": ("polynomial", "neighbours")}
    if full_information:
        cases["quadratic_full_information"] = ("quadratic", "full")
    with staged_directory(out_dir) as stage:  # the reports and the summary, whole or nothing
        for name, (basis, information) in cases.items():
            case, loop = _case(stage / name, problem, basis, information, quick)
            summary["cases"][name] = case
            if name == "report":  # the report's own bases: what Sec. 5.1.3 shows
                claims += _pi_claims(FIGURES.get(example, ""), *loop)
        write_study(stage, {}, summary, claims)
    return summary


def _case(
    directory: Path, problem: Any, basis: str, information: str, quick: bool
) -> tuple[dict[str, Any], tuple[tuple[float, float], float, Any]]:
    """One optimality report into ``directory``; the case's summary, and the closed loop's
    spreads, horizon and result for the claims."""
    from optcoord.io.optimality_report import read_report
    from optcoord.jobs.registry import JOBS
    from optcoord.optimal.closed_loop import closed_loop
    from optcoord.optimal.model_based.pi_settings import PISettings
    from optcoord.optimal.oracles.collocation import CollocationSettings

    job = JOBS["optimality"]
    options = {
        "basis": basis,
        "information": information,
        "settings": PISettings(
            samples=60 if quick else 200, max_iterations=12 if quick else 40, epsilon=1e-14
        ),
        "collocation": CollocationSettings(
            horizon=20 if quick else 30, intervals=100 if quick else 300
        ),
        "iterates": "ends" if quick else "all",
    }
    outcome = job.run(job.prepare(problem, options))
    if "comparison" not in outcome.facts:
        raise RuntimeError(f"{problem.source}, {basis} bases: {outcome.message}")
    job.write(outcome, directory)
    result, comparison = outcome.result, outcome.facts["comparison"]
    final = read_report(directory)["iterations"][-1]["agents"]
    # the claim is judged over 20 s (the figures show the first 5): the nonlinear agents
    # approach consensus with a time constant of about 2.3 s
    ocp = outcome.facts["ocp"]
    settle = closed_loop(
        ocp, result.bases, result.theta, outcome.facts["x0"], horizon=20.0, points=2
    )
    states = settle["x"].reshape(2, ocp.n_agents, ocp.n_states)
    spreads = float(np.ptp(states[0], axis=0).max()), float(np.ptp(states[-1], axis=0).max())
    case = {
        "status": result.status,
        "iterations": result.iterations,
        "final_gaps": [a["gap"] for a in final],
        "final_claimed": [a["claimed"] for a in final],
        "final_actual": [a["actual"] for a in final],
        "final_best_response": [a["best_response"] for a in final],
        "nash_gap_holds": comparison.nash_gap.holds,
        "monotone": comparison.monotone.holds,
        "last_change": result.history[-1].change if result.history else float("inf"),
        "closed_loop_spread": list(spreads),
    }
    return case, (spreads, float(settle["t"][-1]), result)


def _pi_claims(
    figure: str, spreads: tuple[float, float], horizon: float, result: Any
) -> list[Claim]:
    """Sec. 5.1.3's statements about policy iteration with the report's single-node bases."""
    spread0, spread = spreads
    change = result.history[-1].change if result.history else float("inf")
    return [
        Claim(
            "the agents reach consensus under the learned policy",
            f"report Sec. 5.1.3, Figure {figure.split('-')[0]}",
            spread < 1e-2 * spread0,
            f"spread {spread0:.3g} -> {spread:.3g} at t = {horizon:g} s",
        ),
        Claim(
            "the weights of the single-node approximators converge",
            f"report Sec. 5.1.3, Figure {figure.split('-')[-1]}",
            change <= 1e-8,
            f"last change of the weights {change:.3g} after {result.iterations} "
            f"iterations (status {result.status})",
            note=(
                f"status {result.status}: the run stopped at its budget of "
                f"{result.iterations} iterations before the weights' change fell to the "
                "stopping rule's 1e-14; the claim is that they converge, judged on the change "
                "(at most 1e-8), not on that status"
                if result.status == "max_iterations"
                else ""
            ),
        ),
    ]
