"""A campaign's ``summary.html``: the numbers of ``summary.json`` as a person reads them.

The page (:mod:`optcoord.io.html_page`'s look) defines every term it uses, rounds every
number, names the campaign file relative to the page, and for every method: its rates with
their 95% intervals, the answers of sign consensus apart, the failure rate against the drawn
bounds, and the worst cases of every kind of failure with the commands that reproduce each
(run from the page's directory).  Figures: the rates as points with their intervals, the
spreads at half the horizon and at the horizon on a log axis, and the distributions of the
convergence time and of the margin.
"""

from __future__ import annotations

import html
import shlex
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from optcoord.campaign.spec import Campaign
from optcoord.io.figures import figure_png, png_data_uri
from optcoord.io.html_page import Markup, figure, note, number, page, shown_path, table

__all__ = ["ANSWER_TEXT", "CLASS_TEXT", "TERMS", "rates_figure", "summary_page"]

TERMS = (
    (
        "failure rate",
        "the fraction of a method's tasks in which some verdict does not hold "
        "(the task's holds is false), errors included.",
    ),
    (
        "no consensus",
        "sign consensus only: the fraction of tasks whose final spread is above "
        "1e-6 (1 + initial spread) at the horizon, whatever the reason (the table of answers "
        "tells the reasons apart).",
    ),
    ("spread", "the largest over coordinates of max_l x_l - min_l x_l: 0 at consensus."),
    (
        "margin",
        "sign consensus: the smallest B_l - sum_j alpha_lj of the gain conditions over "
        "agents and instants, negative exactly when they fail; optimality: the largest relative "
        "epsilon-Nash gap of the last iterate.",
    ),
    (
        "95% CI",
        "the Wilson score interval of the rate: where the rate of an endless campaign "
        "of the same draws lies, at 95% confidence.",
    ),
)
"""The definition of every term the page uses."""

CLASS_TEXT = {
    "errors": "errors: the task raised",
    "verdict_failed": "some verdict failed",
    "untrusted": "runs not trusted (not a solution of their closed loop)",
    "hypotheses_violated": "gain conditions violated at some instant",
    "not_reached_still_contracting": "consensus not reached, still contracting at the horizon",
    "not_reached_stalled": "consensus not reached, stalled",
    "proof_points_failed": "proof points failed on the simulated run",
}
"""The heading of each kind of failure whose worst cases are listed."""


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
"""The summary's line for each count of the answers (summary.json's ``answers``)."""


def summary_page(campaign: Campaign, table: Any, data: dict[str, Any], out: Path) -> str:
    """summary.html for ``data`` (summary.json's contents) of ``table``, written in ``out``."""
    source, relative = shown_path(str(campaign.source), out)
    where = "relative to this page" if relative else "run the commands from its directory"
    methods = data["methods"]
    body = [
        f"<p>Campaign file <code>{html.escape(source)}</code> ({where}); "
        f"{data['rows']} result rows; digest <code>{html.escape(str(data['digest']))[:12]}"
        "</code>.</p>",
        _overview(methods),
        '<dl class="terms">'
        + "".join(f"<dt>{html.escape(t)}</dt><dd>{html.escape(d)}</dd>" for t, d in TERMS)
        + "</dl>",
        '<h2 id="figures">Figures</h2>',
        *_figures(campaign, table, methods),
    ]
    for k, m in enumerate(methods):
        body += _method(m, f"method-{k}", str(campaign.source), source)
    contents = [("figures", "Figures")] + [
        (f"method-{k}", m["method"][:80]) for k, m in enumerate(methods)
    ]
    return page(f"Campaign {campaign.name}", "\n".join(body), contents=contents)


def _rate(r: dict[str, Any]) -> Any:
    if r["rate"] is None:
        return "n/a (no tasks)"
    lo, hi = r["ci95"]
    interval = f"95% CI {number(lo, 3)}-{number(hi, 3)}"
    return f"{r['count']} of {r['of']} = {number(r['rate'], 3)} ({interval})"


def _overview(methods: list[dict[str, Any]]) -> str:
    rows = [
        [
            m["method"],
            m["tasks"],
            m["errors"],
            _rate(m["failure"]),
            _rate(m["no_consensus"]) if "no_consensus" in m else "\u2013",
            m["seconds"].get("median"),
        ]
        for m in methods
    ]
    header = ["method", "tasks", "errors", "failure rate", "no consensus", "median task (s)"]
    return table(header, rows, digits=3)


def _method(m: dict[str, Any], anchor: str, source: str, shown: str) -> list[str]:
    """One method's section: its answers, its failure rate by drawn bound, its worst cases."""
    parts = [f'<h2 id="{anchor}">{html.escape(m["method"])}</h2>']
    if "answers" in m:
        rows = [[ANSWER_TEXT[k], v] for k, v in m["answers"].items()]
        parts.append(table(["answer (sign consensus)", "runs"], rows))
        a = m["answers"]
        if a["not_reached"]:
            parts.append(note(_no_consensus_sentence(a), "fails"))
    for column in ("failure_by_dwell", "failure_by_delay"):
        if m[column]:
            what = column.removeprefix("failure_by_")
            rows = [
                [
                    f"{number(b['low'], 3)}-{number(b['high'], 3)}",
                    f"{b['count']} of {b['of']}",
                    f"{number(b['ci95'][0], 3)}-{number(b['ci95'][1], 3)}",
                ]
                for b in m[column]
            ]
            parts.append(table([f"drawn {what} (s)", "failures", "95% CI"], rows))
    for name, worst in m["worst_by_class"].items():
        parts.append(f"<h3>Worst cases: {html.escape(CLASS_TEXT[name])}</h3>")
        parts.append(_worst_table(worst, source, shown))
    if not m["worst_by_class"]:
        parts.append(note("No task failed: no worst cases to list."))
    return parts


def _no_consensus_sentence(a: dict[str, int]) -> str:
    """Why trusted runs are counted as 'no consensus', from the answers' counts."""
    return (
        f"{a['not_reached']} of {a['trusted']} trusted runs did not reach consensus by the "
        f"horizon: {a['not_reached_still_contracting']} still contracting (a longer horizon "
        f"may reach it) and {a['not_reached_stalled']} stalled. The theorem promises consensus "
        "in finite time when its gain conditions hold at every instant, not by a given "
        f"horizon; {a['hypotheses_violated']} trusted runs broke those conditions, and the "
        "theorem promises nothing for them. The worst cases of each kind are listed below."
    )


def _worst_table(worst: list[dict[str, Any]], source: str, shown: str) -> str:
    quoted, relative = shlex.quote(source), shlex.quote(shown)
    rows = [
        [
            w["seed"],
            w["status"],
            w["spread_final"],
            w["margin"],
            w["message"][:200],
            Markup(
                "<code>"
                + html.escape(" && ".join(c.replace(quoted, relative) for c in w["commands"]))
                + "</code>"
            ),
        ]
        for w in worst
    ]
    header = ["seed", "status", "final spread", "margin", "message", "reproduce"]
    return table(header, rows, digits=3) + (
        "<p><small>The largest final spreads of the kind first.</small></p>"
    )


def _figures(campaign: Campaign, table: Any, methods: list[dict[str, Any]]) -> list[str]:
    cols = table.to_pydict()  # once for every figure
    out = [
        figure(
            png_data_uri(_rates_png(methods)),
            "failure and no-consensus rates with 95% intervals, per method",
        )
    ]
    spreads = _spreads_png(campaign, cols)
    if spreads is not None:
        out.append(
            figure(
                png_data_uri(spreads),
                "spread at half the horizon and at the horizon, per task (log axis)",
            )
        )
    for column, title in (("t_converged", "convergence time (s)"), ("margin", "margin")):
        png = _histogram_png(campaign, cols, column, title)
        if png is not None:
            out.append(figure(png_data_uri(png), f"distribution of the {title}, per method"))
    return out


def _rates_png(methods: list[dict[str, Any]]) -> bytes:
    return figure_png(rates_figure(methods))


def rates_figure(methods: list[dict[str, Any]]) -> Figure:
    """Each method's failure and no-consensus rates (summary.json's ``methods``) as points
    with their 95% Wilson intervals, one row per method."""
    fig = Figure(figsize=(6.4, 1.2 + 0.45 * max(len(methods), 2)))
    ax = fig.subplots()
    labelled: set[str] = set()
    for k, m in enumerate(methods):
        for shift, key, marker, colour in (
            (-0.12, "failure", "o", "C3"),
            (0.12, "no_consensus", "s", "C0"),
        ):
            r = m.get(key)
            if r is None or r["rate"] is None:
                continue
            lo, hi = r["ci95"]
            ax.errorbar(
                r["rate"],
                k + shift,
                xerr=[[max(r["rate"] - lo, 0.0)], [max(hi - r["rate"], 0.0)]],
                fmt=marker,
                color=colour,
                capsize=3,
                markersize=6,
                label=None if key in labelled else key.replace("_", " ") + " rate",
            )
            labelled.add(key)
    ax.set_yticks(
        range(len(methods)), [_legend_label(m["method"], 30) for m in methods], fontsize=7
    )
    ax.set_xlim(-0.02, 1.02)
    ax.set_xlabel("fraction of tasks")
    ax.grid(axis="x", alpha=0.3)
    if labelled:  # below the axes, so that it never covers a point
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.35), ncol=2)
    fig.tight_layout()
    return fig


def _spreads_png(campaign: Campaign, cols: dict[str, list[Any]]) -> bytes | None:
    fig = Figure(figsize=(6.4, 3.2))
    ax = fig.subplots()
    drawn = False
    for k, method in enumerate(campaign.methods):
        pick = [i for i, m in enumerate(cols["method"]) if m == method.label]
        half = np.array([cols["spread_half"][i] for i in pick], dtype=float)
        final = np.array([cols["spread_final"][i] for i in pick], dtype=float)
        ok = np.isfinite(half) & np.isfinite(final) & (half > 0) & (final > 0)
        if not ok.any():
            continue
        colour = f"C{k % 10}"
        ax.plot(
            np.array([[0.5], [1.0]]).repeat(ok.sum(), 1),
            np.vstack([half[ok], final[ok]]),
            color=colour,
            alpha=0.35,
            linewidth=0.8,
            marker="o",
            markersize=3,
        )
        ax.plot([], [], color=colour, marker="o", label=_legend_label(method.label))
        drawn = True
    if not drawn:
        return None
    ax.set_yscale("log")
    ax.set_xticks([0.5, 1.0], ["half the horizon", "horizon"])
    ax.set_xlim(0.35, 1.15)
    ax.set_ylabel("spread")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return figure_png(fig)


def _histogram_png(
    campaign: Campaign, cols: dict[str, list[Any]], column: str, title: str
) -> bytes | None:
    fig = Figure(figsize=(6.4, 3.2))
    ax = fig.subplots()
    drawn = False
    for method in campaign.methods:
        v = np.array(
            [x for m, x in zip(cols["method"], cols[column], strict=True) if m == method.label],
            dtype=float,
        )
        v = v[np.isfinite(v)]
        if v.size:
            ax.hist(
                v,
                alpha=0.6,
                edgecolor="black",
                linewidth=0.5,
                label=_legend_label(method.label),
                **_bins(v),
            )
            drawn = True
    if not drawn:
        return None
    ax.set_xlabel(title)
    ax.set_ylabel("tasks")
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
