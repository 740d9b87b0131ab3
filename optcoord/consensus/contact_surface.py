"""A sliding surface of the sign law: what the contact solvers (:mod:`optcoord.consensus.contacts`,
:mod:`~optcoord.consensus.contact_patterns`, :mod:`~optcoord.consensus.contact_settling`) all
read, in a module of its own so that none of them imports another for it."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["Contact", "keeps_every_contact"]


@dataclass(frozen=True)
class Contact:
    """One sliding surface.

    ``agent`` meets either another agent of the group (``other`` >= 0, zero delay) or an
    exogenous signal of known slope (``other = -1``, a delayed neighbour value).

    Attributes
    ----------
    agent, other : int
        Local indices; ``other = -1`` for an exogenous signal.
    gain : float
        ``alpha_{agent, other}`` (0 when only ``other`` listens to ``agent``).
    gain_back : float
        ``alpha_{other, agent}`` for a shared undelayed surface, else 0.
    slope : float
        The exogenous signal's slope (``other = -1`` only).
    """

    agent: int
    other: int
    gain: float
    gain_back: float = 0.0
    slope: float = 0.0


def keeps_every_contact(external: Sequence[float], contacts: list[Contact]) -> bool:
    """Whether the constant terms ``external`` alone keep every contact (``d = D e + q = 0``,
    exactly): then every contact slides with ``s = 0`` and ``v = e``, no separation and no
    motion - the convention's answer at both levels, and the only one.  The usual event at
    consensus, where a whole group has no constant terms."""
    for con in contacts:
        there = external[con.other] if con.other >= 0 else con.slope
        if there != external[con.agent]:
            return False
    return True
