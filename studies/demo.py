"""``optcoord demo``: the main job on built-in problems, written as one HTML page.

For now the demo checks the completeness claims of report Section 4.1 and of the
discontinuous-control paper (sequences (7) and (5) and the subsequences of (5)) and draws the
union graphs with their spanning trees.  Later capabilities add their sections here.
"""

from __future__ import annotations

import html
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from optcoord.io.examples import example_path
from optcoord.io.figures import draw_information_graph, figure_png, png_data_uri
from optcoord.io.problem_file import load_problem
from optcoord.io.staged_output import staged_directory, write_json
from optcoord.model.network import union
from verify.completeness import canonical_form, check_sequence

__all__ = ["DEMO_CASES", "DemoCase", "run_demo"]


@dataclass(frozen=True)
class DemoCase:
    """One built-in example: a problem file shipped with the package and the report's claim."""

    file: str
    title: str
    report_says_complete: bool
    source: str


DEMO_CASES = (
    DemoCase(
        "report_sequence_7.toml", "Sequence (7): S1, S2, S3, S4 repeating", True, "report Sec. 4.1"
    ),
    DemoCase(
        "report_sequence_5.toml",
        "Sequence (5) of Example 1",
        True,
        "discontinuous-control paper, Remark 3.1",
    ),
    DemoCase(
        "report_sequence_5_sub_0_2.toml",
        "Subsequence {S(t_3k), S(t_3k+2)} of (5)",
        True,
        "discontinuous-control paper, Remark 3.1",
    ),
    DemoCase(
        "report_sequence_5_sub_1.toml",
        "Subsequence {S(t_3k+1)} of (5)",
        False,
        "implied: agent 1 receives from nobody",
    ),
)


def run_demo(out_dir: str | Path) -> bool:
    """Run every demo case and write ``index.html`` and ``demo.json`` into ``out_dir``.

    Returns True when every verdict agrees with the report.
    """
    rows: list[str] = []
    summary: list[dict[str, Any]] = []
    for case in DEMO_CASES:
        problem = load_problem(example_path(case.file))
        net = problem.network
        verdict = check_sequence(
            net.sparse_matrices(), window=problem.window, periodic=net.periodic
        )
        whole = union(list(problem.network.matrices))
        form = canonical_form(whole.matrix)
        tree = verdict.witness["windows"][0]["tree"] if verdict.witness else np.empty((0, 3))
        fig = draw_information_graph(
            whole,
            blocks=form.blocks,
            tree=tree,
            outline_first=form.complete,
            title="union of the sequence",
        )
        agrees = verdict.holds == case.report_says_complete
        summary.append(
            {
                "file": case.file,
                "title": case.title,
                "holds": verdict.holds,
                "report_says_complete": case.report_says_complete,
                "agrees": agrees,
                "verdict": verdict.to_dict(),
            }
        )
        rows.append(
            _case_html(
                case,
                verdict.message,
                verdict.holds,
                agrees,
                png_data_uri(figure_png(fig)),
                form.permuted(whole.matrix),
                form.permutation,
                tree,
            )
        )
    with staged_directory(out_dir) as stage:
        studies = _run_studies(stage)
        tally = _tally(summary, studies)
        page = _page(rows, tally).replace("</body>", _studies_html(stage, studies) + "</body>")
        (stage / "index.html").write_text(page)
        write_json(
            stage / "demo.json",
            {
                "all_agree_with_report": tally["all_agree"],
                "tally": tally,
                "cases": summary,
                "studies": studies,
            },
        )
    return bool(tally["all_agree"])


def _tally(cases: list[dict[str, Any]], studies: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """What agrees with the report: every completeness case and every claim of every study."""
    from studies import claims_agree

    claims = [c for s in studies.values() for c in s.get("claims", [])]
    return {
        "cases": len(cases),
        "cases_agreeing": sum(bool(c["agrees"]) for c in cases),
        "studies": len(studies),
        "studies_agreeing": sum(claims_agree(s) for s in studies.values()),
        "claims": len(claims),
        "claims_reproduced": sum(bool(c["reproduced"]) for c in claims),
        "claims_declared_not_reproduced": sum(not c["expected"] for c in claims),
        "disagreeing": [
            f"{name}: {c['statement']}"
            for name, s in studies.items()
            for c in s.get("claims", [])
            if not c["agrees"]
        ]
        + [f"{c['title']}: completeness" for c in cases if not c["agrees"]],
        "all_agree": all(bool(c["agrees"]) for c in cases)
        and all(claims_agree(s) for s in studies.values()),
    }


def _run_studies(stage: Path) -> dict[str, dict[str, Any]]:
    """The sign-consensus studies at full size (each takes seconds), in ``stage/studies``."""
    from studies import STUDIES, run_study

    results: dict[str, dict[str, Any]] = {}
    for name in STUDIES:
        out = stage / "studies" / name
        # the optimality studies run at reduced size in the demo (their full size is minutes)
        quick = name not in ("example1", "delay_consensus", "four_robots")
        results[name] = run_study(name, out, quick=quick)
    return results


def _studies_html(stage: Path, studies: dict[str, dict[str, Any]]) -> str:
    """A section per study: its figures (linked files beside the page) and its summary."""
    parts = [
        "<h1>Studies (report Sec. 4.2 and 5.1-5.2)</h1>",
        "<p>The optimality reports of the policy-iteration studies: "
        '<a href="studies/mpi_linear/report/report.html">ring, report\'s bases</a>, '
        '<a href="studies/mpi_linear/quadratic_full_information/report.html">ring, '
        "full-information quadratic bases</a>, "
        '<a href="studies/mpi_nonlinear/report/report.html">nonlinear agents</a>.</p>',
    ]
    for name, summary in studies.items():
        folder = Path("studies") / name
        parts.append(f"<section><h2>{html.escape(name)}</h2>")
        parts.append(f'<p><a href="{folder}/summary.json">summary.json</a></p>')
        for png in sorted((stage / folder).glob("*.png")):
            parts.append(
                f'<img style="max-width:100%" alt="{html.escape(png.stem)}" '
                f'src="{folder}/{png.name}">'
            )
        parts.append(f"<pre>{html.escape(_brief(summary))}</pre></section>")
    return "\n".join(parts)


def _brief(summary: dict[str, object]) -> str:
    import json

    text = json.dumps(summary, indent=1, default=str)
    return text if len(text) < 4000 else text[:4000] + "\n..."


def _case_html(
    case: DemoCase,
    message: str,
    holds: bool,
    agrees: bool,
    image: str,
    permuted: np.ndarray,
    permutation: np.ndarray,
    tree: np.ndarray,
) -> str:
    matrix = "\n".join(" ".join(str(int(v)) for v in row) for row in permuted)
    tree_text = ", ".join(f"{s}&rarr;{r} (S[{k}])" for s, r, k in tree) or "none"
    badge = "complete" if holds else "not complete"
    agree = "agrees with" if agrees else "DISAGREES with"
    return f"""
<section>
  <h2>{html.escape(case.title)}</h2>
  <p><b>Verdict: {badge}</b> &mdash; {html.escape(message)}.
     This {agree} {html.escape(case.source)}.</p>
  <div class="row">
    <img alt="information graph of the union" src="{image}">
    <div>
      <p>Union in canonical order (agents {permutation.tolist()}):</p>
      <pre>{matrix}</pre>
      <p>Spanning tree (sender&rarr;receiver, matrix holding the link): {tree_text}</p>
      <p>Problem file: <code>optcoord/examples/{html.escape(case.file)}</code></p>
    </div>
  </div>
</section>"""


def _page(rows: list[str], tally: dict[str, Any]) -> str:
    counts = (
        f"the {tally['cases']} completeness cases and the {tally['claims']} claims of the "
        f"{tally['studies']} studies ({tally['claims_reproduced']} reproduced, "
        f"{tally['claims_declared_not_reproduced']} declared not reproducible, each with its "
        "reason)"
    )
    status = (
        f"Every verdict agrees with what optcoord declares of the report: {counts}."
        if tally["all_agree"]
        else "Some verdicts disagree with the report: "
        + html.escape("; ".join(tally["disagreeing"]))
        + f". Counted: {counts}."
    )
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>optcoord demo</title>
<style>
 body {{ font-family: sans-serif; max-width: 60em; margin: 2em auto; color: #222; }}
 section {{ border-top: 1px solid #ccc; padding-top: 0.5em; }}
 .row {{ display: flex; gap: 2em; align-items: flex-start; }}
 pre {{ background: #f4f4f4; padding: 0.5em; display: inline-block; }}
</style></head>
<body>
<h1>optcoord demo: sequential completeness (report Sec. 4.1)</h1>
<p>{status} Arrows point from the agent that sends to the agent that receives
(<code>S[i][j] = 1</code>: i receives from j); bold arrows form the spanning tree of the
witness; the outlined agents are the root block.</p>
{"".join(rows)}
</body></html>
"""
