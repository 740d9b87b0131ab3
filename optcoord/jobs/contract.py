"""The job contract: every command and campaign task runs a job in four steps.

A job (one per command, :data:`~optcoord.jobs.registry.JOBS` by name) is an object with

``prepare(problem, options) -> plan``
    validation only, no work: every key, flag and limit is checked, so that a bad input fails
    before anything runs;
``run(plan, *, show_progress=False) -> Outcome``
    the work: the results, every named verdict, and the one ``holds`` that the command's exit
    status and the campaign's row both read;
``write(outcome, directory) -> str``
    the job's files, whole or not at all, and the line that says what was written (jobs that
    write nothing have ``writes = False``);
``summary(outcome) -> dict``
    the plain facts of the outcome: the columns of a campaign row (``status``, ``holds``,
    ``message``, ``verdicts`` and the job's own);

and ``lines(outcome, *, as_json=False)``, what the command prints.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from optcoord.results import NO_VERDICTS, EmptyMapping, Result

__all__ = [
    "NO_FACTS",
    "Job",
    "Outcome",
    "VerdictOnlyJob",
    "following",
    "iteration_bar",
    "reached_bar",
]

NO_FACTS: Mapping[str, Any] = EmptyMapping("NO_FACTS")
"""The facts of an outcome whose job keeps none."""


@dataclass(frozen=True)
class Outcome(Result):
    """What a job's ``run`` returns.

    Attributes
    ----------
    job : str
        The job's name (a key of :data:`~optcoord.jobs.registry.JOBS`).
    status, success, message
        The run's own status: ``success`` is False when it stopped early (a solver's failure,
        an event limit, a non-admissible initial policy), with ``message`` saying why.
    holds : bool
        Everything the job checks holds: the command exits 0 exactly then, and the campaign
        row's ``holds`` is this value.
    verdicts : mapping of str to Verdict
        Every verdict of the run, by name.
    result : object
        The job's own results (a trajectory run, a policy-iteration result, ...).
    facts : mapping
        Job-specific values its ``write`` and ``summary`` need (e.g. the optimality report's
        closed loop).
    """

    job: str
    holds: bool
    result: Any
    facts: Mapping[str, Any] = NO_FACTS

    @classmethod
    def of(
        cls,
        job: str,
        run: Result,
        *,
        holds: bool,
        verdicts: Mapping[str, Any] = NO_VERDICTS,
        result: Any = None,
        facts: Mapping[str, Any] = NO_FACTS,
    ) -> Outcome:
        """The outcome of a job whose own status is its run's (``run``'s ``status``,
        ``success`` and ``message``); ``result`` defaults to ``run``."""
        return cls(
            run.status,
            bool(run.success),
            run.message,
            verdicts=verdicts,
            job=job,
            holds=holds,
            result=run if result is None else result,
            facts=facts,
        )


class Job(Protocol):
    """The four steps of the module docstring."""

    name: str
    writes: bool

    def prepare(self, problem: Any, options: Mapping[str, Any]) -> Any: ...

    def run(self, plan: Any, *, show_progress: bool = False) -> Outcome: ...

    def write(self, outcome: Outcome, directory: str | Path) -> str: ...

    def summary(self, outcome: Outcome) -> dict[str, Any]: ...

    def lines(self, outcome: Outcome, *, as_json: bool = False) -> list[str]: ...


@contextmanager
def following(
    show: bool, description: str, unit: str, total: float | None = None, **options: Any
) -> Iterator[Any]:
    """A progress bar (:mod:`optcoord.progress`) when ``show``, else None: a job draws one for
    the command line, never inside a campaign task.  With a ``total`` the bar shows the time
    left; ``options`` go to tqdm."""
    if not show:
        yield None
        return
    from optcoord import progress

    with progress.bar(total, description, unit=unit, **options) as bar:
        yield bar


class VerdictOnlyJob:
    """The steps of a job that writes nothing and whose row is its verdicts: ``write`` refuses,
    ``summary`` gives ``status``, ``holds``, ``message`` and every verdict."""

    writes = False

    def write(self, outcome: Outcome, directory: str | Path) -> str:
        raise TypeError(f"{outcome.job} writes nothing")

    def summary(self, outcome: Outcome) -> dict[str, Any]:
        return {
            "status": outcome.status,
            "holds": outcome.holds,
            "message": outcome.message,
            "verdicts": {k: v.to_dict() for k, v in outcome.verdicts.items()},
        }


def reached_bar(bar: Any) -> Callable[[float], None] | None:
    """A ``progress(value)`` that moves a progress bar to the value reached (a time, a step),
    capped at its total; None without a bar."""
    if bar is None:
        return None
    return lambda value: bar.update(min(value, bar.total) - bar.n)


def iteration_bar(bar: Any) -> Callable[[int, float], None]:
    """An ``on_iteration(l, change)`` that moves a progress bar."""

    def moved(iteration: int, change: float) -> None:
        bar.update(iteration - bar.n)
        bar.set_postfix_str(f"change {change:.2e}", refresh=False)

    return moved
