"""A campaign's summary: ``summary.json`` and a self-contained ``summary.html``.

Per method: tasks, errors, the failure rate (``holds`` false) and the no-consensus rate
(``reached`` false, sign consensus) with 95% Wilson score intervals; quantiles of the
convergence time and of the margin (figures: their distributions); the failure rate against
the drawn dwell and delay bounds (in quartile bins); and the worst cases - the failed tasks
with the largest final spread (or the smallest margin) - each with the commands that
reproduce it alone (``optcoord draw`` writes the seed's problem file).  Both files are written
whole or not at all (to a hidden temporary, then renamed).
"""

from __future__ import annotations

import itertools
import json
import math
import shlex
from pathlib import Path
from typing import Any

import numpy as np

from optcoord.campaign.spec import Campaign, Method
from optcoord.io.staged_output import write_files
from verify.verdict import to_jsonable

__all__ = ["summarise", "wilson_interval", "write_summary"]

WORST = 5
"""Worst cases listed per method."""


def wilson_interval(failures: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95% by default); (nan, nan) when
    ``n`` is 0."""
    if n == 0:
        return math.nan, math.nan
    p = failures / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def _rate(flags: np.ndarray) -> dict[str, Any]:
    n, bad = int(flags.size), int(np.sum(~flags))
    lo, hi = wilson_interval(bad, n)
    return {"count": bad, "of": n, "rate": bad / n if n else None, "ci95": [lo, hi] if n else None}


def _quantiles(values: np.ndarray) -> dict[str, Any]:
    v = values[np.isfinite(values)]
    if not v.size:
        return {"count": 0}
    q = np.quantile(v, [0.0, 0.1, 0.5, 0.9, 1.0])
    return {
        "count": int(v.size),
        **dict(zip(("min", "p10", "median", "p90", "max"), map(float, q), strict=True)),
    }


def _binned(x: np.ndarray, holds: np.ndarray) -> list[dict[str, Any]]:
    """Failure rate in quartile bins of a drawn value (empty when it was not drawn)."""
    ok = np.isfinite(x)
    if ok.sum() < 4 or np.ptp(x[ok]) == 0:
        return []
    edges = np.unique(np.quantile(x[ok], [0, 0.25, 0.5, 0.75, 1.0]))
    out = []
    for lo, hi in itertools.pairwise(edges):
        inside = ok & (x >= lo) & ((x <= hi) if hi == edges[-1] else (x < hi))
        out.append({"low": float(lo), "high": float(hi), **_rate(holds[inside])})
    return out


def _commands(campaign: Campaign, method: Method, seed: int) -> list[str]:
    """The two commands that reproduce one task, every argument quoted for a POSIX shell
    (:func:`shlex.quote`): a campaign file named ``c;$(touch X).toml`` runs nothing when
    pasted."""
    problem = f"seed{seed}.json"
    draw = f"optcoord draw {shlex.quote(str(campaign.source))} --seed {seed} --out {problem}"
    s = method.settings
    if method.job == "synth_gains":
        flags = "".join(
            f" --{k} {shlex.quote(str(s[k]))}"
            for k in ("theorem", "objective", "horizon")
            if k in s
        )
        run = f"optcoord synth gains {problem}{flags} --out run{seed}"
    elif method.job == "check_completeness":
        window = f" --window {shlex.quote(str(s['window']))}" if "window" in s else ""
        run = f"optcoord check completeness {problem}{window}"
    else:
        flags = "".join(f" --{k} {shlex.quote(str(s[k]))}" for k in ("method", "basis") if k in s)
        run = f"optcoord {method.job} {problem}{flags} --out {method.job}{seed}"
    return [draw, run]


def summarise(campaign: Campaign, table: Any) -> dict[str, Any]:
    """summary.json's contents from the results table
    (:func:`~optcoord.campaign.rows.read_results`)."""
    cols = table.to_pydict()
    method_of = np.asarray(cols["method"], dtype=object)
    out: dict[str, Any] = {
        "campaign": campaign.source,
        "digest": campaign.digest,
        "rows": len(method_of),
        "methods": [],
    }
    for method in campaign.methods:
        pick = method_of == method.label
        get = {k: np.asarray(v, dtype=object)[pick] for k, v in cols.items()}
        holds = get["holds"].astype(bool)
        status = get["status"].astype(str)
        entry: dict[str, Any] = {
            "method": method.label,
            "job": method.job,
            "tasks": int(pick.sum()),
            "errors": int(np.sum(status == "error")),
            "failure": _rate(holds),
            "seconds": _quantiles(get["seconds"].astype(float)),
        }
        if method.job == "synth_gains":
            entry["no_consensus"] = _rate(get["reached"].astype(bool))
            entry["t_converged"] = _quantiles(get["t_converged"].astype(float))
            entry["answers"] = _answers(get, status)
        if method.job in ("synth_gains", "optimality"):
            entry["margin"] = _quantiles(get["margin"].astype(float))
        entry["failure_by_dwell"] = _binned(get["dwell_max"].astype(float), holds)
        entry["failure_by_delay"] = _binned(get["delay"].astype(float), holds)
        entry["worst"] = _worst(campaign, method, get, ~holds)
        entry["worst_by_class"] = {
            name: _worst(campaign, method, get, mask)
            for name, mask in _failure_classes(method.job, get, status).items()
            if mask.any()
        }
        out["methods"].append(entry)
    return out


def _worst(
    campaign: Campaign, method: Method, get: dict[str, np.ndarray], mask: np.ndarray
) -> list[dict[str, Any]]:
    """The ``WORST`` tasks of ``mask`` with the largest final spread (then in table order),
    each with the commands that reproduce it alone."""
    spread = get["spread_final"].astype(float)
    order = np.argsort(-np.nan_to_num(spread, nan=-np.inf), kind="stable")
    return [
        {
            "seed": int(get["seed"][k]),
            "status": str(get["status"][k]),
            "spread_final": to_jsonable(float(spread[k]), null_non_finite=True),
            "spread_half": to_jsonable(float(get["spread_half"][k]), null_non_finite=True),
            "margin": to_jsonable(float(get["margin"][k]), null_non_finite=True),
            "message": str(get["message"][k]),
            "commands": _commands(campaign, method, int(get["seed"][k])),
        }
        for k in order
        if mask[k]
    ][:WORST]


def _failure_classes(
    job: str, get: dict[str, np.ndarray], status: np.ndarray
) -> dict[str, np.ndarray]:
    """Each kind of failure of a method's tasks as a mask: errors, and either (sign consensus)
    the answers of :func:`_answers` that are failures, or (other jobs) a verdict failed."""
    ran = status != "error"
    if job != "synth_gains":
        return {"errors": ~ran, "verdict_failed": ran & ~get["holds"].astype(bool)}
    trusted = ran & get["trusted"].astype(bool)
    missed = trusted & ~get["reached"].astype(bool)
    contracting = missed & (
        get["spread_final"].astype(float) <= STILL_CONTRACTING * get["spread_half"].astype(float)
    )
    return {
        "errors": ~ran,
        "untrusted": ran & ~trusted,
        "hypotheses_violated": trusted & ~get["hypotheses"].astype(bool),
        "not_reached_still_contracting": contracting,
        "not_reached_stalled": missed & ~contracting,
        "proof_points_failed": trusted & ~get["proof_points"].astype(bool),
    }


STILL_CONTRACTING = 0.9
"""A run not at consensus by the horizon is still contracting when its spread at the horizon is
at most this fraction of its spread at half the horizon; else it stalled."""


def _answers(get: dict[str, np.ndarray], status: np.ndarray) -> dict[str, Any]:
    """Sign consensus, four kinds of answer apart.  The simulation's trust first: a run that is
    not a solution of its closed loop (or did not complete) says nothing about the theorem and
    is counted here only.  Of the trusted runs: the hypotheses (gain conditions) violated; the
    conclusion not reached by the horizon, split into runs still contracting at the end (the
    spread at the horizon below that at half the horizon) and runs that stalled; and the proof
    points (monotone extremes, contraction) failing on the simulated run."""
    m = _failure_classes("synth_gains", get, status)
    trusted = ~m["errors"] & ~m["untrusted"]
    count = {k: int(np.sum(v)) for k, v in m.items()}
    return {
        "errors": count["errors"],
        "untrusted": count["untrusted"],
        "trusted": int(np.sum(trusted)),
        "hypotheses_violated": count["hypotheses_violated"],
        "not_reached": count["not_reached_still_contracting"] + count["not_reached_stalled"],
        "not_reached_still_contracting": count["not_reached_still_contracting"],
        "not_reached_stalled": count["not_reached_stalled"],
        "proof_points_failed": count["proof_points_failed"],
        "proof_step_fails_for_a_genuine_solution": int(
            np.sum(trusted & get["proof_genuine_failure"].astype(bool))
        ),
    }


def write_summary(campaign: Campaign, table: Any, out_dir: str | Path) -> dict[str, Any]:
    """Write summary.json and summary.html
    (:func:`~optcoord.campaign.summary_page.summary_page`) into ``out_dir``; returns the JSON
    data."""
    from optcoord.campaign.summary_page import summary_page

    data = summarise(campaign, table)
    out = Path(out_dir)
    write_files(
        {
            out / "summary.json": json.dumps(data, indent=2, allow_nan=False).encode(),
            out / "summary.html": summary_page(campaign, table, data, out).encode(),
        }
    )
    return data
