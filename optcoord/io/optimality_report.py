"""The optimality-comparison report: ``report.html`` (self-contained), ``report.md`` and
``report.json`` (docs/optimality.md, "report.json"), written whole or not at all.

``report.json`` holds ``problem``, ``status`` (of policy iteration), ``initial_states``,
``iterations`` (one entry per iterate with ``iteration`` and ``agents``: one entry per agent
and initial state with ``agent``, ``state``, ``claimed``, ``actual``, ``best_response``,
``gap``, ``status``, ``hjb_max``, ``hjb_rms``, ``tail`` and, for linear agents,
``riccati_best_response`` and ``nash_value``), and the verdicts ``converged``, ``monotone``,
``nash_gap`` as ``Verdict.to_dict()``.  A failed best-response solve has ``null`` numbers and
its IPOPT status, never a value.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from optcoord.errors import SpecError
from optcoord.io.documents import read_json
from optcoord.io.figures import figure_png, png_data_uri
from optcoord.io.staged_output import staged_directory, write_json
from optcoord.optimal.model_based.policy_iteration import PIResult
from verify.optimality import OptimalityComparison
from verify.verdict import to_jsonable

__all__ = ["KEYS", "read_report", "report_data", "write_report"]

KEYS = (
    "problem",
    "status",
    "message",
    "initial_states",
    "iterations",
    "converged",
    "monotone",
    "nash_gap",
)
"""The keys of ``report.json``."""

_COLUMNS = ("claimed", "actual", "best_response", "gap", "hjb_max", "status")


def report_data(
    source: str,
    result: PIResult,
    comparison: OptimalityComparison,
    notes: Sequence[str] = (),
) -> dict[str, Any]:
    """The report.json contract; ``notes``, the sentences on references that could not be
    computed (``notes`` in report.json, shown under the verdicts)."""
    iterations = sorted({r.iteration for r in comparison.rows})
    return {
        "notes": list(notes),
        "problem": source,
        "status": result.status,
        "message": result.message,
        "initial_states": comparison.initial_states,
        "iterations": [
            {
                "iteration": l,
                "agents": [
                    {
                        k: v
                        for k, v in to_jsonable(r.to_dict(), null_non_finite=True).items()
                        if k != "iteration"
                    }
                    for r in comparison.iteration(l)
                ],
            }
            for l in iterations
        ],
        "converged": comparison.converged.to_dict(),
        "monotone": comparison.monotone.to_dict(),
        "nash_gap": comparison.nash_gap.to_dict(),
    }


def _figures(result: PIResult, loop: dict[str, np.ndarray]) -> dict[str, bytes]:
    figs: dict[str, Figure] = {}
    for key, label in (("x", "states x_i"), ("u", "controls u_i"), ("cost", "instantaneous cost")):
        fig = Figure(figsize=(6.0, 2.6))
        ax = fig.add_subplot()
        for k in range(loop[key].shape[1]):
            ax.plot(loop["t"], loop[key][:, k], label=f"{key}[{k}]")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(label)
        ax.legend(fontsize=7, ncol=4)
        fig.tight_layout()
        figs[key] = fig
    fig = Figure(figsize=(6.0, 2.6))
    ax = fig.add_subplot()
    for i in range(len(result.bases)):
        if not result.history:
            break
        values = np.array([rec.theta[i] for rec in result.history])
        for k in range(values.shape[1]):
            ax.plot(
                np.arange(1, values.shape[0] + 1),
                values[:, k],
                marker="o",
                markersize=3,
                label=f"theta[{i}][{k}]" if values.shape[1] * len(result.bases) <= 12 else None,
            )
    ax.set_xlabel("iteration")
    ax.set_ylabel("weights")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6, ncol=3)
    fig.tight_layout()
    figs["theta"] = fig
    return {k: figure_png(f) for k, f in figs.items()}


def _fmt(value: Any) -> str:
    if value is None:
        return "failed"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def _table_rows(data: dict[str, Any]) -> list[list[str]]:
    rows = []
    for it in data["iterations"]:
        for a in it["agents"]:
            rows.append(
                [
                    str(it["iteration"]),
                    str(a["agent"]),
                    str(a["state"]),
                    *[_fmt(a[c]) for c in _COLUMNS],
                ]
            )
    return rows


_HEADER = [
    "iterate",
    "agent",
    "x0",
    "claimed V",
    "actual J",
    "best response",
    "gap",
    "HJB residual (max)",
    "IPOPT status",
]


def write_report(
    out_dir: str | Path,
    source: str,
    result: PIResult,
    comparison: OptimalityComparison,
    loop: dict[str, np.ndarray],
    notes: Sequence[str] = (),
) -> dict[str, Any]:
    """Write report.html, report.md and report.json (with ``notes``, see :func:`report_data`);
    returns the JSON data."""
    data = report_data(source, result, comparison, notes)
    pngs = _figures(result, loop)
    verdicts = [comparison.converged, comparison.monotone, comparison.nash_gap]
    md = [
        f"# Optimality report: {source}",
        "",
        f"Policy iteration: **{result.status}** - {result.message}",
        "",
        "| verdict | holds | message |",
        "|---|---|---|",
    ]
    md += [f"| {v.condition} | {v.holds} | {v.message} |" for v in verdicts]
    md += [f"\nNote: {n}" for n in notes]
    md += ["", "| " + " | ".join(_HEADER) + " |", "|" + "---|" * len(_HEADER)]
    md += ["| " + " | ".join(r) + " |" for r in _table_rows(data)]
    md += ["", "Figures: report.html (states, controls, instantaneous cost, weights)."]
    table = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>"
        for r in _table_rows(data)
    )
    verdict_rows = "".join(
        f"<tr><td>{html.escape(v.condition)}</td><td>{v.holds}</td>"
        f"<td>{html.escape(v.message)}</td></tr>"
        for v in verdicts
    )
    captions = {
        "x": "states x_i(t) (as the report's Figures 6, 10)",
        "u": "controls u_i(t) (Figures 8, 11)",
        "cost": "instantaneous costs r_i(t) (Figures 7, 12)",
        "theta": "weights over the iterations (Figures 9, 13)",
    }
    images = "".join(
        f'<figure><img alt="{captions[k]}" src="{png_data_uri(p)}">'
        f"<figcaption>{captions[k]}</figcaption></figure>"
        for k, p in pngs.items()
    )
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>optimality report</title>
<style>body {{ font-family: sans-serif; max-width: 64em; margin: 2em auto; }}
table {{ border-collapse: collapse; }} td, th {{ border: 1px solid #ccc; padding: 2px 6px; }}
</style></head><body>
<h1>Optimality report</h1>
<p>Problem: <code>{html.escape(source)}</code>.
 Policy iteration: <b>{html.escape(result.status)}</b> &mdash; {html.escape(result.message)}</p>
{"".join(f"<p>Note: {html.escape(n)}</p>" for n in notes)}
<h2>Verdicts</h2><table><tr><th>verdict</th><th>holds</th><th>message</th></tr>{verdict_rows}</table>
<h2>Per iterate and agent</h2>
<p>claimed: the learner's V_i,l(x0); actual: the cost J_i of the joint policy (CVODES);
best response: agent i's optimum with the others at their policies (direct collocation, IPOPT);
gap = actual &minus; best response.</p>
<table><tr>{"".join(f"<th>{h}</th>" for h in _HEADER)}</tr>{table}</table>
<h2>Final policy from the first initial state</h2>{images}
</body></html>
"""
    with staged_directory(out_dir) as stage:
        write_json(stage / "report.json", data)
        (stage / "report.md").write_text("\n".join(md) + "\n")
        (stage / "report.html").write_text(page)
    return data


def read_report(directory: str | Path) -> dict[str, Any]:
    """The ``report.json`` of an optimality run directory, checked for its keys (a failed
    best-response solve's numbers are ``None``).

    Raises
    ------
    SpecError
        Naming the file and the first key that is missing.
    """
    file = Path(directory) / "report.json"
    data = read_json(file)
    if not isinstance(data, dict):
        raise SpecError(str(file), "(top level)", "expected a JSON object")
    for key in KEYS:
        if key not in data:
            raise SpecError(str(file), key, "missing (docs/optimality.md, report.json)")
    return data
