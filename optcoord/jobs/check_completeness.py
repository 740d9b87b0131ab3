"""The job behind ``optcoord check completeness``: sequential completeness (report
Definitions 2-3) of a problem file's network, decided by :func:`verify.completeness.check_sequence`
(docs/completeness.md).

Options: ``window`` (default: the file's ``network.window``, else the checker's default for
the sequence: one period of a periodic list, the whole of a finite one).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from optcoord.errors import SpecError
from optcoord.jobs.contract import Outcome, VerdictOnlyJob
from optcoord.model.problem import MultiagentProblem

__all__ = ["CompletenessJob", "CompletenessPlan"]

_SHOWN_TREE_EDGES = 20


@dataclass(frozen=True)
class CompletenessPlan:
    """A network and the window to check it with."""

    problem: MultiagentProblem
    window: int | None


class CompletenessJob(VerdictOnlyJob):
    """``check completeness``: nothing is written; ``holds`` is the verdict's."""

    name = "check_completeness"

    def prepare(self, problem: MultiagentProblem, options: Mapping[str, Any]) -> CompletenessPlan:
        """The window (an option, else the file's), refused when longer than a finite list."""
        window = options.get("window")
        window = problem.window if window is None else window
        net = problem.network
        if window is not None and not net.periodic and window > len(net):
            raise SpecError(
                problem.source,
                "--window",
                f"a window of {window} is longer than the {len(net)} matrices of a finite sequence",
            )
        return CompletenessPlan(problem, window)

    def run(self, plan: CompletenessPlan, *, show_progress: bool = False) -> Outcome:
        from verify.completeness import check_sequence

        net = plan.problem.network
        verdict = check_sequence(net.sparse_matrices(), window=plan.window, periodic=net.periodic)
        return Outcome(
            job=self.name,
            status="holds" if verdict.holds else "fails",
            success=True,
            message=verdict.message,
            holds=bool(verdict.holds),
            verdicts={"completeness": verdict},
            result=verdict,
        )

    def lines(self, outcome: Outcome, *, as_json: bool = False) -> list[str]:
        d = outcome.result.to_dict()
        return [json.dumps(d, indent=2)] if as_json else [_describe(d)]


def _describe(d: dict[str, Any]) -> str:
    lines = [("HOLDS: " if d["holds"] else "DOES NOT HOLD: ") + d["message"]]
    if d["witness"]:
        for w in d["witness"]["windows"][:3]:
            tree = w["tree"]
            shown = ", ".join(f"{s}->{r}@S[{k}]" for s, r, k in tree[:_SHOWN_TREE_EDGES])
            more = (
                f" (+{len(tree) - _SHOWN_TREE_EDGES} more)" if len(tree) > _SHOWN_TREE_EDGES else ""
            )
            lines.append(
                f"  window from {w['start']}: root block {w['root_block']}; "
                f"spanning tree {shown or '(single agent)'}{more}"
            )
        extra = len(d["witness"]["windows"]) - 3
        if extra > 0:
            lines.append(f"  ... and {extra} more windows (use --json for all)")
    if d["counterexample"]:
        c = d["counterexample"]
        lines.append(
            f"  first failing window: start {c['first_failing_window']['start']}, "
            f"matrices {c['first_failing_window']['matrices']}"
        )
        lines.append(
            "  groups that receive from nobody outside themselves: "
            + "; ".join(str(g) for g in c["groups"])
        )
    return "\n".join(lines)
