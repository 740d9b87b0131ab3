"""One campaign task: draw the seed's problem, run the method's job, verify, return one row.

A task is a pure function of (campaign, method, seed); its ``key`` is the SHA-256 of the
campaign's digest, the method's label and the seed.  Every failure inside a task - a bad draw,
an infeasible gain problem, a solver error - is a row with status ``error`` and its message,
never an exception, so a campaign always has one row per task.

The row's columns are those of :mod:`optcoord.campaign.rows`.
"""

from __future__ import annotations

import hashlib
import json
import time
from typing import Any

from optcoord.campaign.generator import draw_problem
from optcoord.campaign.rows import error_row
from optcoord.campaign.spec import Campaign, Method
from optcoord.io.problem_applications import any_problem
from optcoord.jobs.registry import JOBS
from verify.verdict import to_jsonable

__all__ = ["run_task", "task_key"]


def task_key(campaign: Campaign, method: Method, seed: int) -> str:
    """The content hash of one task."""
    text = json.dumps([campaign.digest, method.label, int(seed)])
    return hashlib.sha256(text.encode()).hexdigest()


def run_task(campaign: Campaign, index: int, seed: int) -> dict[str, Any]:
    """Run method ``index`` on seed ``seed``: one row (see the module docstring)."""
    method = campaign.methods[index]
    row = error_row(task_key(campaign, method, seed), seed, method.label, method.job)
    start = time.perf_counter()
    try:
        data, drawn = draw_problem(campaign, seed)
        row.update(drawn)
        problem = any_problem(data, source=f"{campaign.source}#seed={seed}")
        job = JOBS[method.job]
        facts = job.summary(job.run(job.prepare(problem, dict(method.settings))))
        if "verdicts" in facts:
            facts["verdicts"] = json.dumps(to_jsonable(facts["verdicts"]), allow_nan=False)
        row.update(facts)
    except Exception as exc:  # a task reports, never raises: one row per task
        row["status"], row["message"] = "error", f"{type(exc).__name__}: {exc}"[:2000]
    row["seconds"] = time.perf_counter() - start
    return row
