"""The shape every result of optcoord shares, as scipy's ``OptimizeResult`` or python-control's
``TimeResponseData`` do for their families.

A :class:`Result` says what happened in ``status`` (one of its family's :attr:`Result.STATUSES`,
listed once on the class), whether that is a success, and why in one sentence; ``verdicts``
holds the named checks of :mod:`verify` made on it (empty where none were made).  Each family
of results - gains, trajectories, policy iteration, learning, LQ solutions, best responses,
applications, jobs - subclasses it with its own data.
"""

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

__all__ = ["NO_VERDICTS", "EmptyMapping", "Result"]


class EmptyMapping(Mapping[str, Any]):
    """An empty, immutable (hashable) mapping: the default of a result's mapping fields, shown
    in signatures by its ``name``."""

    def __init__(self, name: str) -> None:
        self._name = name

    def __getitem__(self, key: str) -> Any:
        raise KeyError(key)

    def __iter__(self) -> Iterator[str]:
        return iter(())

    def __len__(self) -> int:
        return 0

    def __hash__(self) -> int:
        return 0

    def __repr__(self) -> str:
        return self._name


NO_VERDICTS: Mapping[str, Any] = EmptyMapping("NO_VERDICTS")
"""The verdicts of a result no check was made on."""


@dataclass(frozen=True)
class Result:
    """``status``, ``success``, ``message`` and the named ``verdicts`` of one computation.

    Attributes
    ----------
    status : str
        One of the family's :attr:`STATUSES`.
    success : bool
        Whether the computation delivered what it was asked (a status of
        :attr:`SUCCESSES`).
    message : str
        Why, in one sentence, naming the agent, the instant or the iteration where it failed.
    verdicts : mapping of str to Verdict
        The named checks made on the result (keyword only; empty by default).

    Raises
    ------
    ValueError
        At construction, for a ``status`` outside the family's :attr:`STATUSES`, or a
        ``success`` that disagrees with :attr:`SUCCESSES`.
    """

    status: str
    success: bool
    message: str
    verdicts: Mapping[str, Any] = field(default=NO_VERDICTS, kw_only=True, repr=False)

    STATUSES: ClassVar[tuple[str, ...]] = ()
    """Every status of the family (empty: the family does not list them)."""
    SUCCESSES: ClassVar[frozenset[str] | None] = None
    """The statuses that are a success (None: the family decides case by case)."""

    def __post_init__(self) -> None:
        family = type(self).__name__
        if self.STATUSES and self.status not in self.STATUSES:
            raise ValueError(
                f"{family}: status {self.status!r} is not one of {', '.join(self.STATUSES)}"
            )
        if self.SUCCESSES is not None and bool(self.success) != (self.status in self.SUCCESSES):
            raise ValueError(
                f"{family}: success={self.success} disagrees with status {self.status!r}"
            )
