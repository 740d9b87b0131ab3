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
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from optcoord.errors import SpecError
from optcoord.io.documents import read_json
from optcoord.io.figures import figure_png, plot_weights, png_data_uri
from optcoord.io.html_page import Markup, figure, note, number, page, shown_path, table
from optcoord.io.staged_output import staged_directory, write_json
from optcoord.optimal.model_based.policy_iteration import PIResult
from verify.optimality import OptimalityComparison
from verify.verdict import to_jsonable

__all__ = [
    "KEYS",
    "TERMS",
    "failure_sentences",
    "read_report",
    "report_data",
    "theorem3_note",
    "write_report",
]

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
    plot_weights(ax, [rec.theta for rec in result.history])
    ax.set_xlabel("iteration")
    fig.tight_layout()
    figs["theta"] = fig
    return {k: figure_png(f) for k, f in figs.items()}


_COLUMNS = (
    ("claimed", "claimed V", 6),
    ("actual", "actual J", 6),
    ("best_response", "best response (collocation)", 6),
    ("riccati_best_response", "best response (Riccati)", 6),
    ("nash_value", "Nash value", 6),
    ("gap", "gap", 3),
    ("hjb_max", "HJB residual (max)", 3),
    ("status", "IPOPT status", 0),
)
"""The report's numeric columns: report.json key, title, significant digits; a reference
column no row has (Riccati and Nash values exist for linear-quadratic problems only) is left
out."""

TERMS = (
    ("claimed V", "the learner's value V_i,l(x0) = Phi_i(x0)^T theta_i,l."),
    (
        "actual J",
        "the cost J_i of the joint policy from x0, integrated by the checker "
        "(scipy DOP853) from the problem's own expressions.",
    ),
    (
        "best response (collocation)",
        "agent i's optimal cost with the others held at their "
        "policies: direct collocation solved by IPOPT (counted only on Solve_Succeeded).",
    ),
    (
        "best response (Riccati)",
        "the same best response from the algebraic Riccati equation "
        "(python-control's care), for linear-quadratic problems.",
    ),
    (
        "Nash value",
        "agent i's value at the Nash equilibrium of the coupled Riccati equations, "
        "for linear-quadratic problems.",
    ),
    ("gap", "actual J - best response (collocation): agent i's epsilon-Nash gap."),
    ("HJB residual (max)", "the largest residual of agent i's HJB equation on sample states."),
)
"""The definition of every column, shown under the table."""


def _cell(value: Any) -> Any:
    return "failed" if value is None else value


def _columns(data: dict[str, Any]) -> list[tuple[str, str, int]]:
    """The columns some row has a value in (the collocation columns always)."""
    rows = [a for it in data["iterations"] for a in it["agents"]]
    optional = ("riccati_best_response", "nash_value")
    return [
        c for c in _COLUMNS if c[0] not in optional or any(r.get(c[0]) is not None for r in rows)
    ]


def _table(data: dict[str, Any]) -> tuple[list[str], list[list[Any]], list[int]]:
    """The per-iterate table: header, rows (numbers unrounded) and digits per column."""
    columns = _columns(data)
    header = ["iterate", "agent", "start", *[title for _, title, _ in columns]]
    rows = [
        [it["iteration"], a["agent"], a["state"], *[_cell(a.get(k)) for k, _, _ in columns]]
        for it in data["iterations"]
        for a in it["agents"]
    ]
    return header, rows, [0, 0, 0, *[d for _, _, d in columns]]


def theorem3_note(comparison: OptimalityComparison, result: PIResult, game: bool) -> str:
    """What the ``monotone (Theorem 3)`` verdict means for this run: what it checks and its
    tolerance, and - when it fails - whether the theorem applies (it is stated for exact
    policy evaluation on the network problem (22), not for a game's players) and whether the
    rise is within the evaluation's own error."""
    what = (
        "Theorem 3 (31): each agent's claimed value V_i,l(x0) does not rise from one iterate to "
        "the next; checked to 1e-12 (1 + |V|), the rounding of the evaluation only."
    )
    v = comparison.monotone
    if v.holds:
        return what
    if game:
        return (
            f"{what} It does not apply here: Theorem 3 is stated for the network problem (22); "
            "a nonzero-sum game's players change each other's costs as they update, so their "
            "values need not fall. The verdict is shown for information and does not count in "
            "the run's verdict."
        )
    w = v.counterexample or {}
    rise, l = float(w.get("rise", 0.0)), int(w.get("first_iteration", 0))
    claimed = next(
        (
            r.claimed
            for r in comparison.rows
            if (r.iteration, r.agent, r.state) == (l, w.get("first_agent"), w.get("state"))
        ),
        math.nan,
    )
    relative = rise / max(abs(claimed), 1e-300)
    error = _evaluation_error(result, l, int(w.get("first_agent", 0)))
    within = (
        f"; it is within the evaluation's own error at that iterate (relative residual "
        f"{error:.2g}): Theorem 3 holds for exact evaluation, and a basis's claimed values "
        "carry the evaluation's error"
        if math.isfinite(error) and relative <= error
        else "; the evaluation was solved far closer than that"
        + (f" (relative residual {error:.2g})" if math.isfinite(error) else "")
        + ", so the rise is real: every agent improves its policy at once (30), and agent "
        "i's value depends on its neighbours' policies, so it can rise when they change "
        "theirs. Theorem 3 rests on a proof for a single policy iteration ([31]); the verdict "
        "marks where that does not carry over, and it does not count in the run's verdict"
    )
    return f"{what} The claimed value rose by {rise:.2g} (relative {relative:.2g}){within}."


def failure_sentences(comparison: OptimalityComparison, game: bool) -> list[str]:
    """What each failed verdict but ``monotone`` (see :func:`theorem3_note`) means for the
    user, and what to try."""
    out = []
    if not comparison.converged.holds:
        out.append(
            "weights stopped does not hold: the weights still changed between the last two "
            "iterates compared, so the last one is not yet policy iteration's answer; the "
            "references below judge it as it is (a larger iteration budget, or a basis that "
            "holds the values, lets it settle)."
        )
    if not comparison.nash_gap.holds:
        where = "a player" if game else "an agent"
        out.append(
            f"epsilon-Nash gap does not hold: {where} could lower its cost by more than the "
            "tolerance by changing its policy alone (the gap column), so the last policies are "
            "not a Nash equilibrium to that tolerance. A basis that cannot represent the values "
            "(a neighbourhood basis on a directed ring or with chords: try --information full) "
            "or a short horizon of the references (the message says so) are the usual causes."
        )
    return out


def _evaluation_error(result: PIResult, iteration: int, agent: int) -> float:
    """The relative residual of agent ``agent``'s evaluation at iteration ``iteration``
    (numbered from 1), nan when not recorded."""
    if not 1 <= iteration <= len(result.history):
        return math.nan
    residuals = result.history[iteration - 1].relative_residual
    return float(residuals[agent]) if agent < len(residuals) else math.nan


def _markdown(
    data: dict[str, Any],
    result: PIResult,
    verdicts: list[Any],
    explained: str,
    shown: tuple[list[str], list[list[Any]], list[int]],
) -> list[str]:
    header, rows, digits = shown
    md = [
        f"# Optimality report: {data['problem']}",
        "",
        f"Policy iteration: **{result.status}** - {result.message}",
        "",
        "| verdict | holds | message |",
        "|---|---|---|",
    ]
    md += [f"| {v.condition} | {v.holds} | {v.message} |" for v in verdicts]
    md += ["", explained]
    md += [f"\nNote: {n}" for n in data["notes"]]
    md += ["", "Initial states (start):", ""]
    md += [f"- {k}: {_vector(x)}" for k, x in enumerate(data["initial_states"])]
    md += ["", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    md += [
        "| "
        + " | ".join(number(c, d) if d else str(c) for c, d in zip(r, digits, strict=True))
        + " |"
        for r in rows
    ]
    md += ["", *[f"- **{t}**: {d}" for t, d in TERMS if t in header]]
    md += ["", "Figures: report.html (states, controls, instantaneous cost, weights)."]
    return md


def _vector(x: Any) -> str:
    return "[" + ", ".join(number(float(v)) for v in np.ravel(x)) + "]"


CAPTIONS = {
    "x": "states x_i(t) (as the report's Figures 6, 10)",
    "u": "controls u_i(t) (Figures 8, 11)",
    "cost": "instantaneous costs r_i(t) (Figures 7, 12)",
    "theta": "weights over the iterations (Figures 9, 13)",
}


def _html(
    data: dict[str, Any],
    result: PIResult,
    verdicts: list[Any],
    explained: str,
    pngs: dict[str, bytes],
    out_dir: str | Path,
    failed: list[str],
    shown: tuple[list[str], list[list[Any]], list[int]],
) -> str:
    header, rows, digits = shown
    verdict_rows = [
        [
            Markup(html.escape(v.condition)),
            Markup(
                f'<span class="{"holds" if v.holds else "broken"}">'
                f"{'holds' if v.holds else 'does not hold'}</span>"
            ),
            v.message,
        ]
        for v in verdicts
    ]
    starts = [[k, _vector(x)] for k, x in enumerate(data["initial_states"])]
    terms = "".join(
        f"<dt>{html.escape(t)}</dt><dd>{html.escape(d)}</dd>" for t, d in TERMS if t in header
    )
    body = [
        f"<p>Problem: <code>{html.escape(shown_path(data['problem'], out_dir)[0])}</code>. "
        "Policy iteration: "
        f"<b>{html.escape(result.status)}</b> &mdash; {html.escape(result.message)}</p>",
        '<h2 id="verdicts">Verdicts</h2>',
        table(["verdict", "holds", "message"], verdict_rows),
        note(explained, "note" if verdicts[1].holds else "why"),
        *[note(text, "fails") for text in failed],
        *[note(n) for n in data["notes"]],
        '<h2 id="iterates">Per iterate and agent</h2>',
        "<p>Initial states (the column <i>start</i>):</p>",
        table(["start", "x0"], starts),
        table(header, rows, digits=[max(d, 1) for d in digits]),
        f'<dl class="terms">{terms}</dl>',
        '<h2 id="figures">Final policy from the first initial state</h2>',
        *[figure(png_data_uri(p), CAPTIONS[k]) for k, p in pngs.items()],
    ]
    contents = [
        ("verdicts", "Verdicts"),
        ("iterates", "Per iterate and agent"),
        ("figures", "Figures"),
    ]
    return page("Optimality report", "\n".join(body), contents=contents)


def write_report(
    out_dir: str | Path,
    source: str,
    result: PIResult,
    comparison: OptimalityComparison,
    loop: dict[str, np.ndarray],
    notes: Sequence[str] = (),
    *,
    game: bool = False,
) -> dict[str, Any]:
    """Write report.html, report.md and report.json (with ``notes``, see :func:`report_data`);
    returns the JSON data.  ``game``: the problem is a game (the Theorem 3 sentence says the
    theorem does not apply to it)."""
    data = report_data(source, result, comparison, notes)
    verdicts = [comparison.converged, comparison.monotone, comparison.nash_gap]
    explained = theorem3_note(comparison, result, game)
    shown = _table(data)  # the same table in both pages
    md = _markdown(data, result, verdicts, explained, shown)
    failed = failure_sentences(comparison, game)
    md += ["", *failed]
    pngs = _figures(result, loop)
    page_html = _html(data, result, verdicts, explained, pngs, out_dir, failed, shown)
    with staged_directory(out_dir) as stage:
        write_json(stage / "report.json", data)
        (stage / "report.md").write_text("\n".join(md) + "\n")
        (stage / "report.html").write_text(page_html)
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
