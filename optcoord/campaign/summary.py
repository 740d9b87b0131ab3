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

import html
import itertools
import json
import math
import shlex
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from optcoord.campaign.spec import Campaign, Method
from optcoord.io.figures import figure_png, png_data_uri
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
        spread = get["spread_final"].astype(float)
        order = np.argsort(-np.nan_to_num(spread, nan=-np.inf), kind="stable")
        worst = [k for k in order if not holds[k]][:WORST]
        entry["worst"] = [
            {
                "seed": int(get["seed"][k]),
                "status": str(status[k]),
                "spread_final": to_jsonable(float(spread[k]), null_non_finite=True),
                "spread_half": to_jsonable(float(get["spread_half"][k]), null_non_finite=True),
                "margin": to_jsonable(float(get["margin"][k]), null_non_finite=True),
                "message": str(get["message"][k]),
                "commands": _commands(campaign, method, int(get["seed"][k])),
            }
            for k in worst
        ]
        out["methods"].append(entry)
    return out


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
    ran = status != "error"
    trusted = ran & get["trusted"].astype(bool)
    reached = get["reached"].astype(bool)
    final = get["spread_final"].astype(float)
    half = get["spread_half"].astype(float)
    missed = trusted & ~reached
    contracting = missed & (final <= STILL_CONTRACTING * half)
    return {
        "errors": int(np.sum(~ran)),
        "untrusted": int(np.sum(ran & ~trusted)),
        "trusted": int(np.sum(trusted)),
        "hypotheses_violated": int(np.sum(trusted & ~get["hypotheses"].astype(bool))),
        "not_reached": int(np.sum(missed)),
        "not_reached_still_contracting": int(np.sum(contracting)),
        "not_reached_stalled": int(np.sum(missed & ~contracting)),
        "proof_points_failed": int(np.sum(trusted & ~get["proof_points"].astype(bool))),
        "proof_step_fails_for_a_genuine_solution": int(
            np.sum(trusted & get["proof_genuine_failure"].astype(bool))
        ),
    }


ANSWER_TEXT = {
    "errors": "errors (the task raised; the message says why)",
    "untrusted": "runs not trusted: the simulation is not a solution of its closed loop, so they "
    "say nothing about the theorem and are counted nowhere below",
    "trusted": "runs trusted (a solution of the closed loop, checked independently)",
    "hypotheses_violated": "hypotheses: the gain conditions fail at some instant",
    "not_reached": "conclusion: consensus not reached by the horizon",
    "not_reached_still_contracting": "... of which still contracting at the horizon (spread at "
    "the end at most 0.9 of the spread at half the horizon: a longer horizon may reach it)",
    "not_reached_stalled": "... of which stalled (the spread shrank by less than 10% over the "
    "second half of the horizon)",
    "proof_points_failed": "proof points (a) monotone extremes or (b) contraction (18)-(19) fail "
    "on the simulated run (the conclusion is counted apart)",
    "proof_step_fails_for_a_genuine_solution": "... of which genuine Filippov solutions through "
    "a tied extreme break point (a) or step (21): the report's proof step fails, not only the "
    "simulated solution's choice (verify.filippov)",
}
"""The summary's line for each count of :func:`_answers`."""


def _figure(campaign: Campaign, table: Any, column: str, title: str) -> bytes | None:
    cols = table.to_pydict()
    fig = Figure(figsize=(6.0, 3.2))
    ax = fig.subplots()
    drawn = False
    for method in campaign.methods:
        v = np.array(
            [x for m, x in zip(cols["method"], cols[column], strict=True) if m == method.label],
            dtype=float,
        )
        v = v[np.isfinite(v)]
        if v.size:
            ax.hist(v, alpha=0.6, label=_legend_label(method.label), **_bins(v))
            drawn = True
    if not drawn:
        return None
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return figure_png(fig)


def _legend_label(text: str, width: int = 60) -> str:
    """A method's label as a legend shows it: literal text (``$`` escaped, so that matplotlib
    never parses it as mathtext) and at most ``width`` characters (a label of a million
    characters is not laid out)."""
    short = text if len(text) <= width else text[: width - 1] + "\u2026"
    return short.replace("$", r"\$")


def _bins(v: np.ndarray) -> dict[str, Any]:
    """Twenty bins over the values' range; one bin of width ``max(1e-3 |v|, 1e-12)`` around
    them when their range is too small for twenty distinct edges (equal margins)."""
    low, high = float(v.min()), float(v.max())
    width = max(1e-3 * max(abs(low), abs(high)), 1e-12)
    if high - low > 1e-9 * width * 20:
        edges = np.linspace(low, high, 21)
        if np.unique(edges).size == 21:
            return {"bins": edges}
    return {"bins": 1, "range": (low - width, high + width)}


def write_summary(campaign: Campaign, table: Any, out_dir: str | Path) -> dict[str, Any]:
    """Write summary.json and summary.html into ``out_dir``; returns the JSON data."""
    data = summarise(campaign, table)
    out = Path(out_dir)
    parts = [
        f"<h1>Campaign {html.escape(campaign.name)}</h1>",
        f"<p>{html.escape(campaign.source)}: {data['rows']} rows</p>",
    ]
    for m in data["methods"]:
        parts.extend(_method_html(m))
    for column, title in (("t_converged", "convergence time (s)"), ("margin", "margin")):
        png = _figure(campaign, table, column, title)
        if png is not None:
            parts.append(f'<img alt="{title}" src="{png_data_uri(png)}">')
    page = "<!doctype html><meta charset=utf-8><title>campaign</title>" + "".join(parts)
    write_files(
        {
            out / "summary.json": json.dumps(data, indent=2, allow_nan=False).encode(),
            out / "summary.html": page.encode(),
        }
    )
    return data


def _method_html(m: dict[str, Any]) -> list[str]:
    """One method's part of summary.html, from its summary.json entry."""
    f = m["failure"]
    rate = "n/a (no rows)"
    if f["rate"] is not None:
        lo, hi = f["ci95"]
        rate = f"{f['rate']:.3f} (95% CI {lo:.3f}-{hi:.3f})"
    which = (
        ": which verdict, and whether it says anything about the theorem, is in the table of "
        "answers below"
        if "answers" in m
        else ""
    )
    parts = [
        f"<h2>{html.escape(m['method'])}</h2><p>{m['tasks']} tasks, {m['errors']} errors; some "
        f"verdict fails (failure rate) in {rate}{which}</p>"
    ]
    if "no_consensus" in m and m["no_consensus"]["of"]:
        c = m["no_consensus"]
        parts.append(
            f"<p>no consensus: {c['count']} of {c['of']} "
            f"(95% CI {c['ci95'][0]:.3f}-{c['ci95'][1]:.3f})</p>"
        )
    if "answers" in m:
        lines = "".join(
            f"<tr><td>{html.escape(ANSWER_TEXT[k])}</td><td>{v}</td></tr>"
            for k, v in m["answers"].items()
        )
        parts.append(f"<table><tr><th>answer</th><th>runs</th></tr>{lines}</table>")
    for column in ("failure_by_dwell", "failure_by_delay"):
        bins = "".join(
            f"<tr><td>{b['low']:.3g}-{b['high']:.3g}</td><td>{b['count']} of {b['of']}</td>"
            f"<td>{b['ci95'][0]:.3f}-{b['ci95'][1]:.3f}</td></tr>"
            for b in m[column]
        )
        if bins:
            what = column.removeprefix("failure_by_")
            parts.append(
                f"<table><tr><th>{what} (s)</th><th>failures</th><th>95% CI</th></tr>{bins}</table>"
            )
    rows = "".join(
        f"<tr><td>{w['seed']}</td><td>{html.escape(w['status'])}</td>"
        f"<td>{w['spread_final']}</td><td>{w['margin']}</td>"
        f"<td><code>{html.escape(' && '.join(w['commands']))}</code></td></tr>"
        for w in m["worst"]
    )
    if rows:
        parts.append(
            "<table><tr><th>seed</th><th>status</th><th>final spread</th>"
            f"<th>margin</th><th>reproduce</th></tr>{rows}</table>"
        )
    return parts
