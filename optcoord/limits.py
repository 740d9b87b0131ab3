"""Resource limits: how large a problem optcoord accepts before doing any work (docs/limits.md).

Every input a user can type is bounded before work starts, so that one line of a problem file
or one flag cannot exhaust the machine: the file's size (checked before it is read), the
number of agents and of matrices, the switching instants and events of a simulated run, the
horizon, and the length and nesting depth of expression strings.  The defaults are generous for
real networks; raise one with ``--limit NAME=VALUE`` on the command line or, in a script,

>>> from optcoord.limits import Limits, current, using
>>> with using(Limits(agents=5_000_000)):
...     current().agents
5000000

A value above a limit is a :class:`~optcoord.errors.LimitError` naming the limit, the value
and the flag that raises it.
"""

from __future__ import annotations

import contextvars
import dataclasses
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from optcoord.errors import LimitError, did_you_mean

__all__ = ["DEFAULTS", "Limits", "current", "parse_limit", "require", "using"]


@dataclass(frozen=True)
class Limits:
    """The largest inputs accepted (each documented in docs/limits.md).

    Attributes
    ----------
    file_bytes : int
        Size of a problem file, checked before reading (16 MiB).
    record_bytes : int
        Size of a record of trajectories (docs/records.md), checked before reading (1 GiB).
    agents : int
        Agents N of a network (1,000,000).
    dense_agents : int
        Agents N for the computations that hold N x N arrays: policy iteration, optimality
        reports, a dense delay matrix, and gain rules given as plain callables (10,000; gain
        synthesis, simulation and the run checks work on the links and are bounded by
        ``agents``, ``events`` and ``states``).
    matrices : int
        Matrices S(t_k) listed in a problem file (100,000).
    instants : int
        Switching instants of one simulated or synthesised run (1,000,000).
    events : int
        Events of one event-driven simulation (1,000,000).
    states : int
        State values a simulated trajectory stores, samples x agents x coordinates
        (100,000,000: 0.8 GB of float64).
    horizon : float
        Seconds of one run (1e7).
    expression_length : int
        Characters of one expression string (10,000).
    expression_depth : int
        Nesting depth of one expression (200).
    expression_degree : int
        Polynomial degree of one expression in its atoms, ``(x+1)**(999*999)`` has 998,001
        (100; :mod:`optcoord.model.expression_size`).
    expression_terms : int
        Monomials of one expression's full expansion, an upper bound computed without
        expanding: ``(p+v+1)**1000`` has 501,501 (10,000).
    campaign_tasks : int
        Tasks (seeds x methods) of one campaign (10,000,000).
    seconds : float
        Wall-clock time of one command (3,600 s): past it the command stops as an interrupted
        one does, with exit 2 and nothing written (a campaign keeps its finished rows).
    """

    file_bytes: int = 16 << 20
    record_bytes: int = 1 << 30
    agents: int = 1_000_000
    dense_agents: int = 10_000
    matrices: int = 100_000
    instants: int = 1_000_000
    events: int = 1_000_000
    states: int = 100_000_000
    horizon: float = 1e7
    expression_length: int = 10_000
    expression_depth: int = 200
    expression_degree: int = 100
    expression_terms: int = 10_000
    campaign_tasks: int = 10_000_000
    seconds: float = 3600.0

    def replace(self, **changes: float) -> Limits:
        """A copy with some limits changed (each checked as by :func:`parse_limit`)."""
        out = self
        for name, value in changes.items():
            out = parse_limit(f"{name}={value}", out)
        return out


DEFAULTS = Limits()
"""The limits in force unless raised."""

_CURRENT: contextvars.ContextVar[Limits] = contextvars.ContextVar(
    "optcoord_limits", default=DEFAULTS
)


def current() -> Limits:
    """The limits in force (:data:`DEFAULTS` unless inside :func:`using`)."""
    return _CURRENT.get()


@contextmanager
def using(limits: Limits) -> Iterator[Limits]:
    """Put ``limits`` in force for the block."""
    token = _CURRENT.set(limits)
    try:
        yield limits
    finally:
        _CURRENT.reset(token)


def parse_limit(text: str, base: Limits = DEFAULTS) -> Limits:
    """``base`` with one limit set from ``"NAME=VALUE"`` (the ``--limit`` flag).

    Raises
    ------
    LimitError
        For an unknown name or a value that is not a positive number of the limit's type.
    """
    names = [f.name for f in dataclasses.fields(Limits)]
    name, sep, value = text.partition("=")
    name = name.strip().replace("-", "_")
    if not sep or name not in names:
        hint = did_you_mean(name, names) if sep else ""
        raise LimitError(f"--limit: {hint}expected NAME=VALUE with NAME one of {', '.join(names)}")
    kind = type(getattr(DEFAULTS, name))
    try:
        number = kind(float(value)) if kind is int else float(value)
    except (ValueError, OverflowError):
        raise LimitError(f"--limit {name}: expected a number, got {value.strip()!r}") from None
    if not (0 < number < float("inf")):
        raise LimitError(f"--limit {name}: expected a finite number > 0, got {value.strip()}")
    changes: dict[str, Any] = {name: number}
    return dataclasses.replace(base, **changes)


def require(name: str, value: float, what: str) -> None:
    """Raise :class:`~optcoord.errors.LimitError` when ``value`` exceeds the limit ``name`` now in
    force.

    ``what`` says what was counted, e.g. ``"agents in network.agents"``.
    """
    bound = getattr(current(), name)
    if value > bound:
        raise LimitError(
            f"{what}: {_shown(value)} is above the limit {name} = {bound:g} "
            f"(raise it with --limit {name}=VALUE)"
        )


def _shown(value: float) -> str:
    """A value for a message: an integer beyond a float (or beyond Python's 4300-digit string
    conversion) by its number of digits."""
    if isinstance(value, int) and value.bit_length() > 64:
        return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
    return f"{value:g}"
