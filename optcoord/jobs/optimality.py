"""The job behind ``optcoord optimality``: policy iteration, then every iterate compared with
the references (docs/optimality.md).

:func:`compare_iterates` is the bridge: optcoord computes the references
(:mod:`optcoord.optimal.references`) and writes the problem as plain data; the verdicts come
from :func:`verify.optimality.compare_iterates`, which evaluates the costs and the closed loop
with its own code.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from optcoord.errors import SpecError
from optcoord.jobs.contract import Outcome, following, iteration_bar
from optcoord.jobs.game import linear_game, run_game_pi
from optcoord.jobs.learn import learn_from_record
from optcoord.jobs.pi import run_pi
from optcoord.model.game import GameProblem
from optcoord.model.problem import MultiagentProblem
from optcoord.optimal.bases import Basis
from optcoord.optimal.collocation import CollocationSettings
from optcoord.optimal.game_ocp import AnyOCP, GameOCP
from optcoord.optimal.lq_games import LQGame
from optcoord.optimal.lq_oracles import LQNetwork, linear_network
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.off_policy import OffPolicyResult, OffPolicySettings
from optcoord.optimal.policy_iteration import IterationRecord, PIResult
from optcoord.optimal.references import basis_data, problem_data, reference_rows
from verify.optimality import OptimalityComparison
from verify.optimality import compare_iterates as verify_iterates

__all__ = ["OptimalityJob", "compare_iterates", "require_comparable", "run_optimality"]


def compare_iterates(
    ocp: AnyOCP,
    bases: Sequence[Basis],
    iterates: Sequence[Sequence[ArrayLike]],
    initial_states: ArrayLike,
    *,
    collocation: CollocationSettings | None = None,
    lq: LQNetwork | LQGame | None = None,
    horizon: float = 40.0,
    samples: int = 200,
    gap_tolerance: float = 1e-4,
    tail_tolerance: float = 1e-9,
    change_tolerance: float = 1e-10,
    seed: int = 0,
    progress: Any = None,
    iterations: Sequence[int] | None = None,
) -> OptimalityComparison:
    """The references of every iterate, checked by :func:`verify.optimality.compare_iterates`.

    Parameters are those of the two functions it joins: ``collocation``, ``lq`` and
    ``progress`` (called with (iterate, count) after each iterate's best responses) go to
    :func:`~optcoord.optimal.references.reference_rows`; the tolerances, ``horizon``,
    ``samples``, ``seed`` and ``iterations`` (the real iteration number of each iterate) to
    the checker.
    """
    references = reference_rows(
        ocp, bases, iterates, initial_states, collocation=collocation, lq=lq, progress=progress
    )
    return verify_iterates(
        problem_data(ocp),
        basis_data(bases),
        iterates,
        initial_states,
        references,
        horizon=horizon,
        samples=samples,
        gap_tolerance=gap_tolerance,
        tail_tolerance=tail_tolerance,
        change_tolerance=change_tolerance,
        seed=seed,
        iterations=iterations,
    )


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


def run_optimality(
    problem: MultiagentProblem | GameProblem,
    *,
    method: str = "model",
    basis: str = "quadratic",
    progress: Any = None,
    data: str | None = None,
    quadrature: str = "trapezoid",
    on_iteration: Any = None,
) -> tuple[PIResult, Any, AnyOCP, np.ndarray]:
    """Policy iteration - or, with ``data``, off-policy learning from that record - then every
    iterate compared with the references of :mod:`verify.optimality` from the problem's
    initial states (the references need the model: f and g).  A ``[game]`` file's players are
    compared from the game's ``initial`` state.  ``on_iteration(l, change)`` follows policy
    iteration, ``progress(done, total)`` the comparison of the iterates."""
    require_comparable(problem, data)
    if isinstance(problem, GameProblem):
        return _game_optimality(
            problem, method=method, basis=basis, progress=progress, on=on_iteration
        )
    if data is not None:
        learned, _ = learn_from_record(
            problem, data, basis=basis, settings=OffPolicySettings(quadrature=quadrature)
        )
        result = as_pi_result(learned)
    else:
        result, _ = run_pi(problem, method=method, basis=basis, on_iteration=on_iteration)
    ocp = NetworkOCP.from_problem(problem)
    assert problem.initial is not None  # require_comparable
    x0 = ocp.network_state(problem.initial)
    return result, _compared(result, ocp, x0, linear_network(ocp), progress), ocp, x0


def require_comparable(problem: MultiagentProblem | GameProblem, data: str | None) -> None:
    """What the comparison needs, checked before any work: the initial states, and with a
    record (``data``, a network only) the model, which the references need.

    Raises
    ------
    SpecError
        Naming the key or flag.
    """
    if isinstance(problem, GameProblem):
        if problem.initial is None:
            raise SpecError(
                problem.source, "game.initial", "the optimality report needs the initial state"
            )
        if data is not None:
            raise SpecError("command line", "--data", "a game is compared from its model only")
        return
    if problem.initial is None:
        raise SpecError(problem.source, "agents", "the optimality report needs `initial` states")
    if data is not None:
        problem.require_models("the comparison with the best response (collocation, Riccati)")


def _game_optimality(
    game: GameProblem, *, method: str, basis: str, progress: Any, on: Any
) -> tuple[PIResult, Any, GameOCP, np.ndarray]:
    result, _ = run_game_pi(game, method=method, basis=basis, on_iteration=on)
    ocp = GameOCP(game)
    x0 = np.asarray(game.initial, dtype=np.float64)
    return result, _compared(result, ocp, x0, linear_game(ocp), progress), ocp, x0


def _compared(
    result: PIResult, ocp: AnyOCP, x0: np.ndarray, lq: LQNetwork | LQGame | None, progress: Any
) -> OptimalityComparison | None:
    """Every iterate of ``result`` against the references from x0; None without iterates."""
    iterates = [rec.theta for rec in result.history]
    if not iterates:
        return None
    return compare_iterates(ocp, result.bases, iterates, [x0], lq=lq, progress=progress)


class OptimalityJob:
    """``optimality``: policy iteration (or learning from ``data``), every iterate compared with
    the references, and the closed loop of the last policy for the report; options
    ``method``, ``basis``, ``data``, ``quadrature``.  ``holds`` when the run succeeded, the
    iterates converged and the last one is an epsilon-Nash equilibrium."""

    name = "optimality"
    writes = True

    def prepare(
        self, problem: MultiagentProblem | GameProblem, options: Mapping[str, Any]
    ) -> tuple[MultiagentProblem | GameProblem, Mapping[str, Any]]:
        require_comparable(problem, options.get("data"))
        return problem, options

    def run(
        self,
        plan: tuple[MultiagentProblem | GameProblem, Mapping[str, Any]],
        *,
        show_progress: bool = False,
    ) -> Outcome:
        from optcoord.io.optimality_report import closed_loop

        problem, o = plan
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
                method=o.get("method", "model"),
                basis=o.get("basis", "quadratic"),
                progress=compared if show_progress else None,
                data=o.get("data"),
                quadrature=o.get("quadrature", "trapezoid"),
                on_iteration=None if learning is None else iteration_bar(learning),
            )
        facts: dict[str, Any] = {
            "problem": problem,
            "method": o.get("method", "model"),
            "what": "learning from the record" if o.get("data") else "policy iteration",
        }
        if comparison is None:
            return Outcome(
                self.name, result.status, False, result.message, False, {}, result, facts
            )
        facts |= {"comparison": comparison, "loop": closed_loop(ocp, result, x0)}
        verdicts = {
            "converged": comparison.converged,
            "monotone": comparison.monotone,
            "nash_gap": comparison.nash_gap,
        }
        holds = bool(result.success and comparison.converged.holds and comparison.nash_gap.holds)
        return Outcome(
            self.name, result.status, result.success, result.message, holds, verdicts, result, facts
        )

    def write(self, outcome: Outcome, directory: str | Path) -> str:
        from optcoord.io.optimality_report import write_report
        from optcoord.jobs.pi import write_pi

        f = outcome.facts
        if "comparison" not in f:
            game = isinstance(f["problem"], GameProblem)
            write_pi(directory, outcome.result, method=f["method"], origin="", players=game)
            return f"no iterates to compare; wrote {directory}/pi.json"
        write_report(directory, f["problem"].source, outcome.result, f["comparison"], f["loop"])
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
        return out
