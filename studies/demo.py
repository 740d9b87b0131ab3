"""``optcoord demo``: every study of the report and the completeness cases, on one HTML page.

The page (:mod:`optcoord.io.html_page`'s look) opens with the tally and a table of contents;
the completeness claims of report Section 4.1 and of the discontinuous-control paper
(sequences (7) and (5) and the subsequences of (5)) with their union graphs and spanning trees;
then every study (:data:`studies.STUDIES`): the report's statements beside the measurements, a
sentence for every claim declared not reproducible and every figure that reads like a failure,
links to the files each study wrote (hidden manifests left out) and its figures.  Off a
terminal, one plain line per finished part goes to standard error (:func:`optcoord.progress.line`).
"""

from __future__ import annotations

import html
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from optcoord import progress
from optcoord.io.examples import example_path
from optcoord.io.figures import draw_information_graph, figure_png, png_data_uri
from optcoord.io.html_page import note, page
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


def run_demo(out_dir: str | Path, *, quick: bool = False) -> bool:
    """Run every demo case and write ``index.html`` and ``demo.json`` into ``out_dir``.

    Returns True when every verdict agrees with the report.  ``quick``: every study at its
    reduced size (the sign-consensus studies otherwise run at full size).
    """
    rows: list[str] = []
    summary: list[dict[str, Any]] = []
    from studies import STUDIES

    with progress.bar(len(DEMO_CASES) + len(STUDIES), "demo", unit="part") as bar:
        started = time.perf_counter()
        for case in DEMO_CASES:
            bar.set_postfix_str(case.file)
            rows.append(_case(case, summary))
            bar.update(1)
        took = time.perf_counter() - started
        progress.line(f"demo: {len(DEMO_CASES)} completeness cases done in {took:.1f} s")
        with staged_directory(out_dir) as stage:
            studies = _run_studies(stage, bar, quick)
            tally = _tally(summary, studies)
            (stage / "index.html").write_text(_page(rows, tally, _studies_html(stage, studies)))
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


def _case(case: DemoCase, summary: list[dict[str, Any]]) -> str:
    """One completeness case: its verdict appended to ``summary``, its HTML returned."""
    problem = load_problem(example_path(case.file))
    net = problem.network
    verdict = check_sequence(net.sparse_matrices(), window=problem.window, periodic=net.periodic)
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
    return _case_html(
        case,
        verdict.message,
        verdict.holds,
        agrees,
        png_data_uri(figure_png(fig)),
        form.permuted(whole.matrix),
        form.permutation,
        tree,
    )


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


def _run_studies(stage: Path, bar: Any, quick_all: bool) -> dict[str, dict[str, Any]]:
    """The sign-consensus studies at full size (each takes seconds), in ``stage/studies``."""
    from studies import STUDIES, run_study

    results: dict[str, dict[str, Any]] = {}
    for k, name in enumerate(STUDIES, 1):
        bar.set_postfix_str(name)
        out = stage / "studies" / name
        # the optimality studies run at reduced size in the demo (their full size is minutes)
        quick = quick_all or name not in ("example1", "delay_consensus", "four_robots")
        started = time.perf_counter()
        results[name] = run_study(name, out, quick=quick)
        results[name]["seconds"] = round(time.perf_counter() - started, 1)
        bar.update(1)
        took = results[name]["seconds"]
        progress.line(f"demo: study {name} done in {took:.1f} s ({k} of {len(STUDIES)})")
    return results


def _studies_html(stage: Path, studies: dict[str, dict[str, Any]]) -> str:
    """A section per study: what the report states beside what was measured (a table), a
    sentence for every claim declared not reproducible and for every figure that reads like a
    failure, links to every report and file the study wrote, and its figures."""
    parts = [
        '<h2 id="studies">Studies (report Sec. 4.2-6)</h2>',
        "<p>Each study reruns a simulation of the report (the optimality studies at reduced "
        "size; <code>optcoord study NAME</code> runs one at full size) and sets its "
        "measurements beside what the report states.</p>",
        _contents(studies),
    ]
    for name, summary in studies.items():
        folder = Path("studies") / name
        parts.append(f'<section id="{html.escape(name)}"><h3>{html.escape(name)}</h3>')
        parts.append(_claims_table(summary.get("claims", [])))
        for c in summary.get("claims", []):
            if not c["expected"]:
                why = f"Declared not reproducible: {c['statement']}. Why: {c['why']}"
                parts.append(note(why, "why"))
            if c.get("note"):
                parts.append(note(f"Note: {c['note']}"))
        files = [
            p.relative_to(stage).as_posix()
            for p in sorted((stage / folder).rglob("*"))
            if p.suffix in (".html", ".md", ".json") and p.is_file() and not _hidden(p, stage)
        ]
        links = ", ".join(f'<a href="{html.escape(f)}">{html.escape(f)}</a>' for f in files)
        parts.append(f"<p>Written: {links}.</p>")
        for png in sorted((stage / folder).glob("*.png")):
            parts.append(
                f'<img alt="{html.escape(png.stem)}" src="{folder.as_posix()}/{png.name}">'
            )
        parts.append("</section>")
    return "\n".join(parts)


def _hidden(path: Path, root: Path) -> bool:
    """A file the user does not open: a dot-file (the run directories' manifests) or one in
    a dot-directory below ``root``."""
    return any(part.startswith(".") for part in path.relative_to(root).parts)


def _contents(studies: dict[str, dict[str, Any]]) -> str:
    """One row per study: its claims reproduced, declared not reproducible, and its time."""
    rows = []
    for name, summary in studies.items():
        claims = summary.get("claims", [])
        agree = all(c["agrees"] for c in claims) and bool(claims)
        reproduced = sum(bool(c["reproduced"]) for c in claims)
        declared = sum(not c["expected"] for c in claims)
        rows.append(
            f'<tr><td><a href="#{html.escape(name)}">{html.escape(name)}</a></td>'
            f"<td>{reproduced} of {len(claims)}</td><td>{declared}</td>"
            f"<td>{'yes' if agree else '<b>NO</b>'}</td>"
            f"<td>{summary.get('seconds', '')}</td></tr>"
        )
    return (
        "<table><tr><th>study</th><th>claims reproduced</th><th>declared not reproducible"
        "</th><th>as declared</th><th>seconds</th></tr>" + "".join(rows) + "</table>"
    )


def _claims_table(claims: list[dict[str, Any]]) -> str:
    """The report's statements beside the measurements, with the verdict of each."""
    if not claims:
        return "<p><b>This study declares no claim.</b></p>"
    rows = []
    for c in claims:
        if c["agrees"]:
            verdict = "reproduced" if c["reproduced"] else "not reproduced, as declared"
        else:
            verdict = "<b>DISAGREES with what the study declares</b>"
        rows.append(
            f"<tr><td>{html.escape(c['statement'])}<br><small>{html.escape(c['source'])}"
            f"</small></td><td>{html.escape(str(c['measured']))}</td><td>{verdict}</td></tr>"
        )
    return (
        '<table class="claims"><tr><th>the report states</th><th>measured here</th>'
        "<th>verdict</th></tr>" + "".join(rows) + "</table>"
    )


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
  <h3>{html.escape(case.title)}</h3>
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


def _page(rows: list[str], tally: dict[str, Any], studies: str) -> str:
    """The whole page: the tally, the contents, the completeness cases, then ``studies``."""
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
    body = f"""<p>{status}</p>
<h2 id="completeness">Sequential completeness (report Sec. 4.1)</h2>
<p>Arrows point from the agent that sends to the agent that receives
(<code>S[i][j] = 1</code>: i receives from j); bold arrows form the spanning tree of the
witness; the outlined agents are the root block.</p>
{"".join(rows)}
{studies}"""
    contents = [("completeness", "Sequential completeness"), ("studies", "Studies")]
    return page(
        "optcoord demo: the report's studies and completeness cases",
        body,
        lead="Every simulation of the report rerun, each beside what the report states.",
        contents=contents,
    )
