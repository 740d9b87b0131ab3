"""One campaign task: draw the seed's problem, run the method's job, verify, return one row.

A task is a pure function of (campaign, method, seed); its ``key`` is the SHA-256 of the
campaign's digest, the method's label and the seed.  Every failure inside a task - a bad draw,
an infeasible gain problem, a solver error - is a row with status ``error`` and its message,
never an exception, so a campaign always has one row per task.

Row columns (docs/campaigns.md): ``key``, ``seed``, ``method``, ``job``, ``status``,
``holds`` (every verdict of the task holds); for sign consensus the four kinds of answer apart:
``trusted`` (the simulation's trust: the run is a solution of its closed loop), ``hypotheses``
(the theorem's gain conditions hold at every instant), ``reached`` (its conclusion: consensus
reached, the final spread - the largest over coordinates of max_l x_l - min_l x_l - at most
1e-6 (1 + initial spread)), ``proof_points`` (the proof's points (a) monotone extremes and (b)
contraction (18)-(19) hold on the simulated run), ``proof_genuine_failure`` (a Theorem 1 run
whose proof points fail: genuine Filippov solutions through its tied extremes break point (a) or
step (21), :func:`verify.filippov.check_tied_extremes`, so the proof's step fails, not only the
simulated solution); ``margin`` (sign consensus: the independent
checker's smallest ``B_l - sum_j alpha_lj`` over agents and instants, in gain units, negative
exactly when ``hypotheses`` is false; optimality: the largest relative epsilon-Nash gap of the
last iterate),
``spread_final``, ``spread_half`` (the spread at half the horizon: a run still contracting
at its end has spread_final < spread_half), ``t_converged`` (the first time the spread is
within that tolerance; NaN if never), ``seconds``, ``dwell_max``, ``delay``, ``message``
and ``verdicts`` (the verdicts as JSON).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from typing import Any

import numpy as np

from optcoord.campaign.generator import draw_problem
from optcoord.campaign.spec import Campaign, Method
from optcoord.io.problem_file import problem_from_dict

__all__ = ["COLUMNS", "run_task", "task_key"]

COLUMNS = (
    "key",
    "seed",
    "method",
    "job",
    "status",
    "holds",
    "trusted",
    "hypotheses",
    "reached",
    "proof_points",
    "proof_genuine_failure",
    "margin",
    "spread_final",
    "spread_half",
    "t_converged",
    "seconds",
    "dwell_max",
    "delay",
    "message",
    "verdicts",
)
"""The columns of every result row, in order."""

CONSENSUS_TOLERANCE = 1e-6
"""Reached: the spread is at most this times (1 + the initial spread)."""


def task_key(campaign: Campaign, method: Method, seed: int) -> str:
    """The content hash of one task."""
    text = json.dumps([campaign.digest, method.label, int(seed)])
    return hashlib.sha256(text.encode()).hexdigest()


def run_task(campaign: Campaign, index: int, seed: int) -> dict[str, Any]:
    """Run method ``index`` on seed ``seed``: one row (see the module docstring)."""
    method = campaign.methods[index]
    row: dict[str, Any] = {
        "key": task_key(campaign, method, seed),
        "seed": int(seed),
        "method": method.label,
        "job": method.job,
        "status": "error",
        "holds": False,
        "trusted": False,
        "hypotheses": False,
        "reached": False,
        "proof_points": False,
        "proof_genuine_failure": False,
        "margin": math.nan,
        "spread_final": math.nan,
        "spread_half": math.nan,
        "t_converged": math.nan,
        "dwell_max": math.nan,
        "delay": math.nan,
        "message": "",
        "verdicts": "{}",
    }
    start = time.perf_counter()
    try:
        data, drawn = draw_problem(campaign, seed)
        row.update(drawn)
        problem = problem_from_dict(data, source=f"{campaign.source}#seed={seed}")
        row.update(_JOBS[method.job](problem, dict(method.settings)))
    except Exception as exc:  # a task reports, never raises: one row per task
        row["status"], row["message"] = "error", f"{type(exc).__name__}: {exc}"[:2000]
    row["seconds"] = time.perf_counter() - start
    return row


def _synth_gains(problem: Any, settings: dict[str, Any]) -> dict[str, Any]:
    from optcoord.jobs.synth_gains import run_sign_consensus

    run = run_sign_consensus(
        problem,
        theorem=settings.get("theorem"),
        objective=settings.get("objective"),
        horizon=settings.get("horizon"),
    )
    traj = run.trajectory
    spread = np.asarray(traj.spread, dtype=np.float64).max(axis=1)  # the worst coordinate
    tol = CONSENSUS_TOLERANCE * (1.0 + float(spread[0]))
    within = np.flatnonzero(spread <= tol)
    margin = run.gain_conditions.margin  # the checker's, so that margin and hypotheses agree
    verdicts = {
        "gain_conditions": run.gain_conditions.to_dict(),
        "lyapunov": run.lyapunov.to_dict(),
        "consistency": run.consistency.to_dict(),
        **({} if run.filippov is None else {"filippov": run.filippov.to_dict()}),
    }
    return {
        "status": traj.status,
        "holds": bool(run.holds),
        "trusted": bool(traj.success and run.consistency.holds),
        "hypotheses": bool(run.gain_conditions.holds),
        "reached": bool(spread[-1] <= tol),
        "proof_points": bool(run.lyapunov.holds),
        "proof_genuine_failure": bool(run.filippov is not None and not run.filippov.holds),
        "margin": float(margin) if margin is not None else math.nan,
        "spread_final": float(spread[-1]),
        "spread_half": float(spread[min(np.searchsorted(traj.t, traj.t[-1] / 2), spread.size - 1)]),
        "t_converged": float(traj.t[within[0]]) if within.size else math.nan,
        "message": traj.message,
        "verdicts": json.dumps(verdicts, default=_plain),
    }


def _check_completeness(problem: Any, settings: dict[str, Any]) -> dict[str, Any]:
    from verify.completeness import check_sequence

    net = problem.network
    window = settings.get("window", len(net))
    verdict = check_sequence(net.sparse_matrices(), window=window, periodic=net.periodic)
    return {
        "status": "holds" if verdict.holds else "fails",
        "holds": bool(verdict.holds),
        "message": verdict.message,
        "verdicts": json.dumps({"completeness": verdict.to_dict()}, default=_plain),
    }


def _pi(problem: Any, settings: dict[str, Any]) -> dict[str, Any]:
    from optcoord.jobs.pi import run_pi

    result, _ = run_pi(
        problem, method=settings.get("method", "model"), basis=settings.get("basis", "quadratic")
    )
    return {
        "status": result.status,
        "holds": bool(result.success),
        "message": result.message,
        "verdicts": json.dumps({"pi": {"status": result.status, "message": result.message}}),
    }


def _optimality(problem: Any, settings: dict[str, Any]) -> dict[str, Any]:
    from optcoord.jobs.optimality import run_optimality

    result, comparison, _, _ = run_optimality(
        problem, method=settings.get("method", "model"), basis=settings.get("basis", "quadratic")
    )
    if comparison is None:
        return {"status": result.status, "holds": False, "message": result.message}
    verdicts = {
        "converged": comparison.converged.to_dict(),
        "nash_gap": comparison.nash_gap.to_dict(),
    }
    last = comparison.iteration(max(r.iteration for r in comparison.rows))
    gap = max((abs(r.gap) / (1.0 + r.best_response) for r in last), default=math.nan)
    return {
        "status": result.status,
        "holds": bool(comparison.converged.holds and comparison.nash_gap.holds),
        "margin": float(gap),
        "message": comparison.nash_gap.message,
        "verdicts": json.dumps(verdicts, default=_plain),
    }


_JOBS = {
    "synth_gains": _synth_gains,
    "check_completeness": _check_completeness,
    "pi": _pi,
    "optimality": _optimality,
}


def _plain(value: Any) -> Any:
    """JSON for numpy values inside verdicts."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return str(value)
