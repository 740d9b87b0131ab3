"""A sliding surface of the sign law: what the contact solvers (:mod:`optcoord.consensus.contacts`,
:mod:`~optcoord.consensus.contact_patterns`, :mod:`~optcoord.consensus.contact_settling`) all
read, in a module of its own so that none of them imports another for it."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Contact"]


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
