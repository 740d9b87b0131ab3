"""Exact answers of the sliding convention (:mod:`optcoord.consensus.contacts`): the velocities
of a chosen sign pattern settled to every agent's own scale, one agent's monotone root, and the
fixed points of a group's own answers.

A solver's tolerance is relative to the largest number it is given, while the sign law is
homogeneous of degree one in each agent's gains: near consensus a group's gains span 1e-12 to 1,
and what a MILP calls a slide may be a separation at an agent's own scale.  Everything here is
exact up to :data:`SETTLE_RTOL` of the numbers of the agents concerned.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from optcoord.consensus.contact_surface import Contact

__all__ = [
    "SETTLE_RTOL",
    "fixed_point_velocities",
    "settle",
    "settle_together",
    "settle_values",
    "single_agent_velocity",
]

FloatArray = NDArray[np.float64]

SETTLE_RTOL = 1e-12
"""What :func:`_settle` forgives, relative to the magnitude of an agent's numbers: above the
rounding that gain synthesis leaves between gains that are equal in exact arithmetic (seen at
1e-14), far below what :mod:`verify.run_consistency` refuses (1e-9 of an agent's gains)."""


def settle(
    external: FloatArray,
    contacts: list[Contact],
    structure: NDArray[np.int8],
    guess: FloatArray,
) -> FloatArray | None:
    """The velocities of a sign pattern, exact where a solver's tolerance would not be.

    The contacts marked sliding (0) join their agents into components that move at one
    velocity ``w``: the slope of a delayed signal a member slides along, else the solver's
    ``guess`` (the mean over the component).  Each member a admits the interval
    ``[r_a - g_a, r_a + g_a]``, ``r_a`` its constant and separating terms, ``g_a`` the gains of
    its sliding contacts (its Filippov set, term by term); ``w`` is put inside the intersection
    of its members' intervals.  Returns None when the intersection is empty, sliding slopes
    disagree, or a separating contact does not separate its way, beyond rounding of the
    numbers involved (``8 eps`` of their magnitude)."""
    out = settle_values(
        np.asarray(external, dtype=np.float64).tolist(),
        contacts,
        np.asarray(structure).tolist(),
        np.asarray(guess, dtype=np.float64).tolist(),
    )
    return None if out is None else np.array(out)


def settle_values(
    external: list[float], contacts: list[Contact], sides: list[int], guesses: list[float]
) -> list[float] | None:
    """:func:`settle` in floats: a group has a few agents, for which numpy's cost per call is
    the whole cost."""
    m = len(external)
    parent = list(range(m))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    centre = list(external)
    reach = [0.0] * m
    size = [abs(e) for e in centre]
    for con, side in zip(contacts, sides, strict=True):
        size[con.agent] += abs(con.gain)
        if con.other >= 0:
            size[con.other] += abs(con.gain_back)
        if side == 0:
            reach[con.agent] += con.gain
            if con.other >= 0:
                reach[con.other] += con.gain_back
                parent[find(con.agent)] = find(con.other)
        else:
            centre[con.agent] += con.gain * side
            if con.other >= 0:
                centre[con.other] -= con.gain_back * side
    out = [0.0] * m
    members: dict[int, list[int]] = {}
    for a in range(m):
        members.setdefault(find(a), []).append(a)
    slopes: dict[int, list[float]] = {}  # of the delayed signals each component slides along
    for con, side in zip(contacts, sides, strict=True):
        if side == 0 and con.other < 0:
            slopes.setdefault(find(con.agent), []).append(con.slope)
    for root, group in members.items():
        if len(group) == 1 and root not in slopes:  # _component_velocity of one free agent
            a = group[0]
            out[a] = min(max(guesses[a], centre[a] - reach[a]), centre[a] + reach[a])
            continue
        w = _component_velocity(group, slopes.get(root, []), (centre, reach, size), guesses)
        if w is None:
            return None
        for a in group:
            out[a] = w
    for con, side in zip(contacts, sides, strict=True):
        if side == 0:
            continue
        there = out[con.other] if con.other >= 0 else con.slope
        rate = there - out[con.agent]
        if side * rate < -SETTLE_RTOL * (abs(there) + abs(out[con.agent])):
            return None  # a contact said to separate one way moves the other
    return out


def settle_together(
    external: list[float], contacts: list[Contact], guesses: list[float]
) -> list[float] | None:
    """:func:`settle_values` of a connected group of undelayed contacts that all slide (one
    component moving as one): the same numbers without the general bookkeeping."""
    m = len(external)
    reach = [0.0] * m
    size = [abs(e) for e in external]
    for con in contacts:
        size[con.agent] += abs(con.gain)
        size[con.other] += abs(con.gain_back)
        reach[con.agent] += con.gain
        reach[con.other] += con.gain_back
    w = _component_velocity(list(range(m)), [], (list(external), reach, size), guesses)
    return None if w is None else [w] * m


def _component_velocity(
    group: list[int],
    slopes: list[float],
    intervals: tuple[list[float], list[float], list[float]],
    guess: list[float],
) -> float | None:
    """The one velocity of a sliding component of :func:`settle`: the slope it slides along,
    else the guess's mean put exactly inside every member's interval ``centre +- reach``, the
    smallest member's last (``size``: each member's magnitude, for the rounding forgiven);
    None when there is none."""
    centre, reach, size = intervals
    low = [centre[a] - reach[a] - SETTLE_RTOL * size[a] for a in group]
    high = [centre[a] + reach[a] + SETTLE_RTOL * size[a] for a in group]
    if max(low) > min(high):
        return None  # no common velocity within every member's own interval
    if slopes:
        w = slopes[0]
        if any(abs(q - w) > SETTLE_RTOL * max(abs(q), abs(w)) for q in slopes):
            return None
        if any(w < lo or w > hi for lo, hi in zip(low, high, strict=True)):
            return None
        return w
    w = sum(guess[a] for a in group) / len(group)
    for a in sorted(group, key=lambda b: -size[b]):  # the smallest member last:
        w = min(max(w, centre[a] - reach[a]), centre[a] + reach[a])  # exactly inside
    return w


def single_agent_velocity(external: float, slopes: FloatArray, gains: FloatArray) -> float:
    """One agent meeting exogenous signals: the unique v with
    ``v - e in sum_c a_c Sgn(q_c - v)``.

    ``H(v) = v - e - sum_c a_c Sgn(q_c - v)`` is increasing, so its root is at the first
    signal level ``q`` where the set ``H(q)`` reaches zero: at ``q`` itself when the set holds
    zero, else in the open stretch below ``q``, where ``H`` is ``v`` minus a constant - clipped
    to that stretch, so that rounding never leaves no answer."""
    levels = np.unique(slopes)
    below = -np.inf
    for q in levels:
        above = float(gains[slopes > q].sum() - gains[slopes < q].sum())
        here = float(gains[slopes == q].sum())
        if q - external - above + here >= 0.0:  # the top of H(q) reaches zero
            if q - external - above - here <= 0.0:
                return float(q)  # slides along the signals of slope q
            stretch = external + float(gains[slopes >= q].sum() - gains[slopes < q].sum())
            return float(min(max(stretch, below), q))
        below = float(q)
    return float(max(external - float(gains.sum()), below))  # above every signal


def fixed_point_velocities(external: FloatArray, contacts: list[Contact]) -> FloatArray | None:
    """A solution of the group's inclusion taken term by term, exact at every scale: the
    least or the greatest fixed point of the agents' own answers, whichever moves less.

    Agent a's velocity given everybody else's is the unique root of its own inclusion
    ``v_a - e_a in sum_c alpha_c Sgn(level_c - v_a)`` (:func:`single_agent_velocity`), the levels
    being the velocities of the agents it touches and the slopes of the delayed signals.  That
    answer does not decrease when a level rises, so the map from all velocities to all answers
    is monotone and its fixed points form a lattice (Tarski): iterated from the lowest
    velocities it reaches the least, from the highest the greatest, each in finitely many
    steps (every value is a level or a sum of the agent's own numbers).  A fixed point puts
    every agent exactly inside its own Filippov set, term by term, with the agents that slide
    together at one float.  Used when neither the MILP's pattern nor every pattern settles:
    the MILP's tolerance is relative to the group's largest number, and a group whose gains
    span 1e-12 to 1 decides its small agents at their own scale only this way.  None if an
    iteration has not settled after ``20 (m + p)`` rounds."""
    m = external.size
    mine: list[list[tuple[int, float, float]]] = [[] for _ in range(m)]  # (other, gain, slope)
    reach = np.zeros(m)
    for con in contacts:
        if con.gain > 0:
            mine[con.agent].append((con.other, con.gain, con.slope))
            reach[con.agent] += con.gain
        if con.other >= 0 and con.gain_back > 0:
            mine[con.other].append((con.agent, con.gain_back, 0.0))
            reach[con.other] += con.gain_back

    def answers(v: FloatArray) -> FloatArray:
        out = external.astype(np.float64)
        for a in range(m):
            if mine[a]:
                slopes = np.array([q if b < 0 else v[b] for b, _, q in mine[a]])
                gains = np.array([g for _, g, _ in mine[a]])
                out[a] = single_agent_velocity(float(external[a]), slopes, gains)
        return out

    # the velocities stay within [least, greatest] of 0, the constant terms and the slopes: an
    # answer never leaves that range when the levels are inside it, so a group at the maximum
    # (constant terms and slopes <= 0) never moves up, nor one at the minimum down
    levels = [0.0, *external.tolist(), *(c.slope for c in contacts if c.other < 0)]
    floor, ceiling = min(levels), max(levels)
    ends = []
    for start in (np.maximum(external - reach, floor), np.minimum(external + reach, ceiling)):
        v = start.astype(np.float64)
        for _ in range(20 * (m + len(contacts))):
            new = answers(v)
            if np.array_equal(new, v):
                break
            v = new
        else:
            return None
        ends.append(v)
    low, high = ends
    return low if np.abs(low - external).sum() <= np.abs(high - external).sum() else high
