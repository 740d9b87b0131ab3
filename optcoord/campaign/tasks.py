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

from optcoord.campaign.generator import draw_problem
from optcoord.campaign.spec import Campaign, Method
from optcoord.io.problem_file import problem_from_dict
from optcoord.jobs.registry import JOBS
from verify.verdict import to_jsonable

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
        job = JOBS[method.job]
        facts = job.summary(job.run(job.prepare(problem, dict(method.settings))))
        if "verdicts" in facts:
            facts["verdicts"] = json.dumps(to_jsonable(facts["verdicts"]), allow_nan=False)
        row.update(facts)
    except Exception as exc:  # a task reports, never raises: one row per task
        row["status"], row["message"] = "error", f"{type(exc).__name__}: {exc}"[:2000]
    row["seconds"] = time.perf_counter() - start
    return row
