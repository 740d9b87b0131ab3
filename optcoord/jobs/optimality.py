"""The job behind ``optcoord optimality``: policy iteration, then every iterate compared with
the references (docs/optimality.md).

:func:`compare_iterates` is the bridge: optcoord computes the references
(:mod:`optcoord.optimal.oracles.references`) and writes the problem as plain data; the verdicts come
from :func:`verify.optimality.compare_iterates`, which evaluates the costs and the closed loop
with its own code.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike

from optcoord.errors import SpecError
from optcoord.io.records import RecordFile
from optcoord.jobs.contract import Outcome, following, iteration_bar
from optcoord.jobs.families import PIPlan, ProblemFile, family
from optcoord.jobs.learn import identify_and_iterate, learn_from_record, record_settings
from optcoord.jobs.pi import run_pi
from optcoord.model.problem import MultiagentProblem
from optcoord.optimal.bases import Basis
from optcoord.optimal.closed_loop import closed_loop
from optcoord.optimal.from_data.off_policy import OffPolicyResult
from optcoord.optimal.games.lq_games import LQGame
from optcoord.optimal.model_based.pi_settings import PISettings
from optcoord.optimal.model_based.policy_iteration import IterationRecord, PIResult
from optcoord.optimal.ocp import OptimalControlProblem
from optcoord.optimal.oracles.collocation import CollocationSettings
from optcoord.optimal.oracles.lq_oracles import LQNetwork
from optcoord.optimal.oracles.references import basis_data, problem_data, reference_rows
from verify.optimality import OptimalityComparison
from verify.optimality import compare_iterates as verify_iterates

__all__ = [
    "ALGORITHMS",
    "INFORMATION",
    "ITERATES",
    "OptimalityJob",
    "OptimalityOptions",
    "compare_iterates",
    "run_optimality",
]


def compare_iterates(
    ocp: OptimalControlProblem,
    bases: Sequence[Basis],
    iterates: Sequence[Sequence[ArrayLike]],
    initial_states: ArrayLike,
    *,
    collocation: CollocationSettings | None = None,
    lq: LQNetwork | LQGame | None = None,
    progress: Any = None,
    **check: Any,
) -> OptimalityComparison:
    """The references of every iterate, checked by :func:`verify.optimality.compare_iterates`.

    ``collocation``, ``lq`` and ``progress`` (called with (iterate, count) after each
    iterate's best responses) go to
    :func:`~optcoord.optimal.oracles.references.reference_rows`; ``check`` - the checker's
    ``horizon``, ``samples``, ``gap_tolerance``, ``tail_tolerance``, ``change_tolerance``,
    ``seed`` and ``iterations`` (the real iteration number of each iterate), with the
    checker's defaults - to :func:`verify.optimality.compare_iterates`.
    """
    references = reference_rows(
        ocp, bases, iterates, initial_states, collocation=collocation, lq=lq, progress=progress
    )
    data = problem_data(ocp), basis_data(bases)
    return verify_iterates(*data, iterates, initial_states, references, **check)


def as_pi_result(learned: OffPolicyResult) -> PIResult:
    """An off-policy learning run in the form the optimality report reads: its iterates'
    weights, with ranks, conditions and residuals from its diagnostics."""
    records = tuple(
        IterationRecord(
            theta=tuple(np.asarray(t, dtype=np.float64) for t in h["theta"]),
            rank=tuple(int(d["rank"]) for d in h["agents"]),
            condition=tuple(float(d["condition"]) for d in h["agents"]),
            residual_norm=tuple(float(d["residual"]) for d in h["agents"]),
            probe_values=tuple(np.zeros(0) for _ in h["agents"]),
            change=float(h["change"]),
            relative_residual=tuple(float(d["residual"]) for d in h["agents"]),
        )
        for h in learned.history
        if h.get("change") is not None
    )
    return PIResult(
        learned.status,
        learned.success,
        learned.message,
        learned.theta,
        learned.iterations,
        records,
        learned.bases,
    )


ITERATES = ("all", "ends")
"""Which iterates are compared: every one, or the first and the last two (quick studies)."""

ALGORITHMS = ("off-policy", "output-error")
"""How a record is learned from: model-free, or by identifying linear agents first."""

INFORMATION = ("neighbours", "full")
"""A network agent's value basis over its neighbourhood, or over every other agent."""


@dataclass(frozen=True)
class OptimalityOptions:
    """The options of :class:`OptimalityJob` (and of ``optcoord optimality``).

    Attributes
    ----------
    method : str
        ``model`` or ``data`` policy evaluation (:data:`~optcoord.optimal.names.PI_METHODS`).
    basis : str
        The value bases' kind (:data:`~optcoord.optimal.names.BASES`).
    information : str
        ``neighbours`` (the report's distributed bases) or ``full`` (every other agent's state).
    data : str or None
        A record to learn from in place of policy iteration from the model.
    algorithm : str
        With ``data``: ``off-policy`` (model-free) or ``output-error`` (the agents identified
        from the record, then policy iteration on them; a network's linear agents only).
    quadrature, interval, tolerance : str, int, float, or None
        With ``data``: the learner's quadrature rule, steps per interval and evaluation
        tolerance (None: :class:`~optcoord.optimal.from_data.off_policy.OffPolicySettings`'
        defaults).
    mapping : str or None
        With ``data`` a robot log: the mapping file of its topics (docs/records.md).
    settings : PISettings or None
        Policy iteration's settings (default: ``PISettings(method=method)``).
    collocation : CollocationSettings or None
        The best responses' collocation settings (default: ``CollocationSettings()``).
    iterates : str
        ``all`` or ``ends`` (:data:`ITERATES`).
    """

    method: str = "model"
    basis: str = "quadratic"
    information: str = "neighbours"
    data: str | None = None
    algorithm: str = "off-policy"
    quadrature: str | None = None
    interval: int | None = None
    tolerance: float | None = None
    mapping: str | None = None
    settings: PISettings | None = None
    collocation: CollocationSettings | None = None
    iterates: str = "all"

    @classmethod
    def from_mapping(cls, options: Mapping[str, Any]) -> OptimalityOptions:
        """From a job's options mapping (missing keys: the defaults), checked.

        Raises
        ------
        SpecError
            For an ``information``, ``iterates`` or ``algorithm`` that is not one of its
            choices.
        """
        names = {f.name for f in fields(cls)}
        made = cls(**{k: v for k, v in options.items() if k in names and v is not None})
        for key, value, allowed in (
            ("information", made.information, INFORMATION),
            ("iterates", made.iterates, ITERATES),
            ("algorithm", made.algorithm, ALGORITHMS),
        ):
            if value not in allowed:
                raise SpecError("options", key, f"expected one of {', '.join(allowed)}")
        return made


def run_optimality(
    problem: ProblemFile,
    options: OptimalityOptions | None = None,
    *,
    plan: PIPlan | None = None,
    progress: Any = None,
    on_iteration: Any = None,
) -> tuple[PIResult, Any, OptimalControlProblem, np.ndarray]:
    """Policy iteration - or, with ``options.data``, off-policy learning from that record -
    then the iterates compared with the references of :mod:`verify.optimality` from the
    problem's initial states (the references need the model: f and g).

    ``plan`` is :func:`~optcoord.jobs.pi.prepare_pi`'s, when already made;
    ``on_iteration(l, change)`` follows policy iteration, ``progress(done, total)`` the
    comparison of the iterates.  Returns the result, the comparison (None without iterates),
    the OCP and the initial network state.
    """
    o = options or OptimalityOptions()
    kind = family(problem)
    kind.require_comparable(problem, o.data)
    if o.data is not None:
        result = _learned(problem, o, RecordFile(o.data, o.mapping))
    else:
        plan = plan or kind.prepare_pi(problem, o.basis, o.information)
        settings = o.settings or PISettings(method=o.method)
        result, _ = run_pi(problem, settings=settings, on_iteration=on_iteration, plan=plan)
    ocp, x0, lq = kind.comparison_start(problem)
    numbers = list(range(1, len(result.history) + 1))
    if o.iterates == "ends" and len(numbers) > 3:  # the first and the last two, as numbered
        numbers = numbers[:1] + numbers[-2:]
    if not numbers:
        return result, None, ocp, x0
    comparison = compare_iterates(
        ocp,
        result.bases,
        [result.history[k - 1].theta for k in numbers],
        [x0],
        collocation=o.collocation,
        lq=lq,
        progress=progress,
        iterations=numbers,
    )
    return result, comparison, ocp, x0


def _learned(problem: ProblemFile, o: OptimalityOptions, source: RecordFile) -> PIResult:
    """The run learned from the record by ``o.algorithm``, as the report reads it.

    Raises
    ------
    SpecError
        On the record, when output-error could not identify an agent (the fit's message).
    """
    rule = record_settings(vars(o))
    if o.algorithm == "output-error":
        network = cast(MultiagentProblem, problem)
        found, _, _ = identify_and_iterate(
            network, source, basis=o.basis, settings=rule, information=o.information
        )
        if found.pi is None:
            raise SpecError(str(o.data), "x", found.message)
        return replace(found.pi, status=found.status, success=found.success, message=found.message)
    learned, _ = learn_from_record(
        problem, source, basis=o.basis, settings=rule, information=o.information
    )
    return as_pi_result(learned)


NO_NASH = (
    "no Nash reference: the problem is linear-quadratic, but the coupled-Riccati iteration "
    "converged from none of its starts (the consensus feedback, the iterates' linearised "
    "policies, the joint LQR of all inputs); the epsilon-Nash gaps are against the best "
    "responses only"
)
"""The report's note when an LQ problem has no Nash column."""


def _notes(comparison: OptimalityComparison) -> list[str]:
    """What the report says about references it could not compute: an LQ problem (its
    Riccati best responses are there) without a Nash value."""
    rows = comparison.rows
    lq = any(r.riccati_best_response is not None for r in rows)
    if lq and all(r.nash_value is None for r in rows):
        return [NO_NASH]
    return []


class OptimalityJob:
    """``optimality``: policy iteration (or learning from ``data``), every iterate compared with
    the references, and the closed loop of the last policy for the report; options
    those of :class:`OptimalityOptions`.  ``holds`` when the run succeeded, the
    iterates converged and the last one is an epsilon-Nash equilibrium."""

    name = "optimality"
    writes = True

    def prepare(
        self, problem: ProblemFile, options: Mapping[str, Any]
    ) -> tuple[ProblemFile, OptimalityOptions, PIPlan | None]:
        o = OptimalityOptions.from_mapping(options)
        kind = family(problem)
        kind.require_comparable(problem, o.data)
        if o.data is not None:
            record_settings(vars(o))
            if o.algorithm not in kind.algorithms:
                raise SpecError(
                    "command line", "--algorithm", f"a {kind.noun} learns off-policy only"
                )
        plan = None if o.data is not None else kind.prepare_pi(problem, o.basis, o.information)
        return problem, o, plan

    def run(
        self,
        plan: tuple[ProblemFile, OptimalityOptions, PIPlan | None],
        *,
        show_progress: bool = False,
    ) -> Outcome:
        problem, o, prepared = plan
        with (
            following(show_progress, "policy iteration", "iteration") as learning,
            following(show_progress, "comparing iterates", "iterate") as comparing,
        ):

            def compared(done: int, total: int) -> None:
                learning.close()
                comparing.total = total
                comparing.update(done - comparing.n)

            result, comparison, ocp, x0 = run_optimality(
                problem,
                o,
                plan=prepared,
                progress=compared if show_progress else None,
                on_iteration=None if learning is None else iteration_bar(learning),
            )
        facts: dict[str, Any] = {
            "problem": problem,
            "method": o.method,
            "what": "learning from the record" if o.data else "policy iteration",
            "ocp": ocp,
            "x0": x0,
        }
        if comparison is None:
            # no iterate to compare: a run that yields no report
            return Outcome(result.status, False, result.message, self.name, False, result, facts)
        facts |= {
            "comparison": comparison,
            "loop": closed_loop(ocp, result.bases, result.theta, x0),
            "notes": _notes(comparison),
        }
        verdicts = {
            "converged": comparison.converged,
            "monotone": comparison.monotone,
            "nash_gap": comparison.nash_gap,
        }
        holds = bool(result.success and comparison.converged.holds and comparison.nash_gap.holds)
        return Outcome.of(self.name, result, holds=holds, verdicts=verdicts, facts=facts)

    def write(self, outcome: Outcome, directory: str | Path) -> str:
        from optcoord.io.optimality_report import write_report
        from optcoord.jobs.pi import write_pi

        f = outcome.facts
        if "comparison" not in f:
            players = family(f["problem"]).players
            write_pi(directory, outcome.result, method=f["method"], origin="", players=players)
            return f"no iterates to compare; wrote {directory}/pi.json"
        notes = f.get("notes", ())
        game = family(f["problem"]).players
        report = (f["problem"].source, outcome.result, f["comparison"], f["loop"], notes)
        write_report(directory, *report, game=game)
        return f"wrote {directory}/report.html, report.md, report.json"

    def summary(self, outcome: Outcome) -> dict[str, Any]:
        if "comparison" not in outcome.facts:
            return {"status": outcome.status, "holds": False, "message": outcome.message}
        comparison = outcome.facts["comparison"]
        last = comparison.iteration(max(r.iteration for r in comparison.rows))
        gap = max((abs(r.gap) / (1.0 + r.best_response) for r in last), default=math.nan)
        return {
            "status": outcome.status,
            "holds": outcome.holds,
            "margin": float(gap),
            "message": comparison.nash_gap.message,
            "verdicts": {
                "converged": comparison.converged.to_dict(),
                "nash_gap": comparison.nash_gap.to_dict(),
            },
        }

    def lines(self, outcome: Outcome, *, as_json: bool = False) -> list[str]:
        f = outcome.facts
        out = [f"{f['what']}: {outcome.status.upper()}: {outcome.message}"]
        for v in outcome.verdicts.values():
            out.append(
                ("HOLDS: " if v.holds else "DOES NOT HOLD: ") + f"{v.condition}: {v.message}"
            )
        if "comparison" in f and not f["comparison"].monotone.holds:
            from optcoord.io.optimality_report import theorem3_note

            game = family(f["problem"]).players
            out.append("  " + theorem3_note(f["comparison"], outcome.result, game))
        return out
