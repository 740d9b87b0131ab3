"""The sliding convention of :mod:`optcoord.consensus.contacts` for a small tree of undelayed
surfaces (three or four agents in contact through two or three surfaces, the most frequent
group after a pair), in floats.

It is the route :func:`~optcoord.consensus.contacts.contact_velocities` takes for any group -
the group moving as one when it can, else the enumeration of its sign patterns of
:mod:`optcoord.consensus.contact_patterns`, settled by
:func:`~optcoord.consensus.contact_settling.settle` - with the same tests on the same numbers:
the group scaled by a power of two, the plausibility prune, each pattern's square system, its
sliding values within ``1 + 1e-12`` of ``[-1, 1]``, its separating contacts faster than
``1e-12`` of the group's scale, one answer to that tolerance.  The systems have at most two
unknowns, solved in closed form, but the one of a tree of four agents moving as one (three, by
numpy); a system is singular when its condition number exceeds ``1e12``, as in the
enumeration.  Before the prune, the patterns that one contact rules out alone are skipped
(``_Tree._candidates``: a superset of the plausible ones, so the prune decides as before).
On a group of a few agents numpy's cost per call is nearly the whole cost of that route; here a
group costs a third to a fifth of it.  What it cannot decide - a singular pattern the prune
keeps, two answers, nothing that settles - it hands back (None), and the general route decides.
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np
from numpy.typing import NDArray

from optcoord.consensus.contact_patterns import every_pattern, group_bound
from optcoord.consensus.contact_settling import settle_together, settle_values
from optcoord.consensus.contact_surface import Contact

__all__ = ["is_small_tree", "tree_velocities"]

FloatArray = NDArray[np.float64]

_MAX_COND = 1e12
"""The condition number above which a pattern's system is singular (as the enumeration's)."""


def is_small_tree(m: int, contacts: list[Contact]) -> bool:
    """Whether m agents in contact form a tree of two or three undelayed surfaces (a connected
    group of ``m - 1`` surfaces: no cycle)."""
    return 3 <= m <= 4 and len(contacts) == m - 1 and all(c.other >= 0 for c in contacts)


@functools.cache
def _patterns(p: int) -> tuple[tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]], ...]:
    """Per sign pattern of p contacts, in :func:`every_pattern`'s order: the signs, the sliding
    contacts and the separating ones."""
    out = []
    for row in every_pattern(p).tolist():
        sliding = tuple(c for c in range(p) if row[c] == 0)
        out.append((tuple(row), sliding, tuple(c for c in range(p) if row[c] != 0)))
    return tuple(out)


def tree_velocities(external: list[float], contacts: list[Contact]) -> list[float] | None:
    """The velocities of a small tree of undelayed surfaces (:func:`is_small_tree`) by the
    convention, or None when the general route must decide.

    Parameters
    ----------
    external : list of float
        ``e_l``: the sum of the terms of agent l that are not contacts.
    contacts : list of Contact
        The group's surfaces, every ``other >= 0``.
    """
    e = external
    magnitude = max(map(abs, e))
    for c in contacts:
        magnitude = max(magnitude, abs(c.gain), abs(c.gain_back))
    if magnitude == 0.0:
        return [0.0] * len(e)
    unit = 2.0 ** math.ceil(math.log2(magnitude))  # dividing by a power of two is exact
    tree = _Tree([v / unit for v in e], contacts, unit)
    try:
        together = tree.together()
    except _Singular:
        return None  # the general route tries the least-motion LP with every contact sliding
    if together is not None:
        settled = settle_together(e, contacts, [v * unit for v in together])
        if settled is not None:
            return settled
    found = tree.enumerated(apart=together is None)
    if found is None:
        return None
    v, sign = found
    return settle_values(e, contacts, list(sign), [w * unit for w in v])


class _Tree:
    """A tree's linear data, scaled: ``v = e + G s`` (``g[c]``: the (agent, coefficient) pairs
    of contact c's column) and ``d_c = v[other_c] - v[agent_c]``."""

    def __init__(self, e: list[float], contacts: list[Contact], unit: float) -> None:
        self.e = e
        self.ends = [(c.agent, c.other) for c in contacts]
        self.g = g = [((c.agent, c.gain / unit), (c.other, -c.gain_back / unit)) for c in contacts]
        # dg[i][j]: the rate of contact i per unit of contact j's sliding value (D G)
        dg: list[list[float]] = []
        for agent, other in self.ends:
            row: list[float] = []
            for (one, k_one), (two, k_two) in g:  # the coefficients of other and agent
                row.append(
                    (k_one if other == one else k_two if other == two else 0.0)
                    - (k_one if agent == one else k_two if agent == two else 0.0)
                )
            dg.append(row)
        self.dg = dg
        self.every = self._reach(tuple(range(len(g))))  # each agent's |G| over all its contacts
        gains = 0.0
        for (_, k_agent), (_, k_other) in g:
            gains += abs(k_agent)
            gains += abs(k_other)
        self.rounding = 1e-12 * (sum(map(abs, e)) + gains)  # plausible's: of the group's numbers
        self.tolerance = 1e-12 * group_bound(contacts, unit)  # the rate that counts as zero

    def _rate(self, v: list[float], c: int) -> float:
        agent, other = self.ends[c]
        return v[other] - v[agent]

    def together(self) -> list[float] | None:
        """The group moving as one (every contact sliding), as ``contacts._together`` finds
        it; None when it cannot.  Raises :class:`_Singular` when its system is singular."""
        e, reach = self.e, self.every
        low, high = -math.inf, math.inf  # the intersection of the agents' Filippov intervals
        for v, r in zip(e, reach, strict=True):
            low, high = max(low, v - r), min(high, v + r)
        if low > high + 1e-12 * (max(map(abs, e)) + max(reach)):
            return None
        return self._solve(e, tuple(range(len(self.g))), (), ())

    def enumerated(self, *, apart: bool) -> tuple[list[float], tuple[int, ...]] | None:
        """:func:`~optcoord.consensus.contact_patterns.enumerated_velocities`: the last
        consistent pattern and its velocities, or None (a plausible singular pattern, none,
        or two answers)."""
        found: list[tuple[list[float], tuple[int, ...]]] = []
        reach: list[float] = []
        reached: tuple[int, ...] | None = None
        candidates = self._candidates()
        for sign, sliding, separating in _patterns(len(self.g)):
            if sign not in candidates:
                continue  # ruled out by one of its contacts alone
            if sliding != reached:  # the patterns come grouped by sliding set
                reach, reached = self._reach(sliding), sliding
            base = self._plausible_base(sign, separating, reach)
            if base is None:
                continue
            try:
                v = self._solve(base, sliding, separating, sign)
            except _Singular:
                if apart and not separating:
                    continue  # the group moving as one is known not to: no reason to give up
                return None
            if v is not None:
                found.append((v, sign))
        if not found:
            return None
        first = found[0][0]
        tol = self.tolerance
        if any(abs(a - b) > tol for v, _ in found[1:] for a, b in zip(v, first, strict=True)):
            return None  # two consistent answers: the MILP's least separation decides
        return found[-1]

    def _candidates(self) -> set[tuple[int, ...]]:
        """The sign patterns that no contact rules out alone: a side of a contact is ruled out
        when its agents' Filippov intervals, each widened by the largest effect of the agent's
        other contacts, fail the test of :meth:`_plausible_base` by more than its rounding.
        The widened intervals hold those of every pattern with that side, so every plausible
        pattern is a candidate (the rounding counted twice covers that of the bounds)."""
        e, slack, every = self.e, 2.0 * self.rounding, self.every
        sides: list[list[int]] = []
        for (agent, k_agent), (other, k_other) in self.g:
            near_rest, far_rest = every[agent] - abs(k_agent), every[other] - abs(k_other)
            near, far = e[agent], e[other]
            allowed = []
            if far + k_other + far_rest >= near + k_agent - near_rest - slack:
                allowed.append(1)
            if far - k_other - far_rest <= near - k_agent + near_rest + slack:
                allowed.append(-1)
            low = max(near - every[agent], far - every[other])
            if low <= min(near + every[agent], far + every[other]) + slack:
                allowed.append(0)
            sides.append(allowed)
        return set(itertools.product(*sides))

    def _reach(self, sliding: tuple[int, ...]) -> list[float]:
        """Each agent's ``|G|`` summed over the ``sliding`` contacts: the half-width of its own
        Filippov interval when those contacts slide."""
        reach = [0.0] * len(self.e)
        for c in sliding:
            (agent, k_agent), (other, k_other) = self.g[c]
            reach[agent] += abs(k_agent)
            reach[other] += abs(k_other)
        return reach

    def _plausible_base(
        self, sign: tuple[int, ...], separating: tuple[int, ...], reach: list[float]
    ) -> list[float] | None:
        """:func:`~optcoord.consensus.contact_patterns.plausible` of one pattern (``reach``: its
        sliding contacts' :meth:`_reach`): its base ``e + G s`` (the sliding values at zero),
        or None when the pattern is ruled out."""
        centre = list(self.e)
        for c in separating:
            (agent, k_agent), (other, k_other) = self.g[c]
            side = sign[c]
            centre[agent] += k_agent * side
            centre[other] += k_other * side
        rounding = self.rounding
        for (agent, other), side in zip(self.ends, sign, strict=True):
            near_low, near_high = centre[agent] - reach[agent], centre[agent] + reach[agent]
            far_low, far_high = centre[other] - reach[other], centre[other] + reach[other]
            if side == 0:  # the intervals meet (max and min written out: no call)
                low = far_low if far_low > near_low else near_low
                ok = low <= (far_high if far_high < near_high else near_high) + rounding
            elif side > 0:
                ok = far_high >= near_low - rounding
            else:
                ok = far_low <= near_high + rounding
            if not ok:
                return None
        return centre

    def _solve(
        self,
        base: list[float],
        sliding: tuple[int, ...],
        separating: tuple[int, ...],
        sign: tuple[int, ...],
    ) -> list[float] | None:
        """One pattern's velocities from its :meth:`_base` (None: inconsistent); raises
        :class:`_Singular`."""
        v = list(base)
        if sliding:
            # row i: the rate of sliding contact i per unit of sliding value j
            system = [[self.dg[i][j] for j in sliding] for i in sliding]
            rhs = [-self._rate(v, i) for i in sliding]
            free = _solve_small(system, rhs)
            for c, s in zip(sliding, free, strict=True):
                if abs(s) > 1.0 + 1e-12:
                    return None
                (agent, k_agent), (other, k_other) = self.g[c]
                v[agent] += k_agent * s
                v[other] += k_other * s
        tol, ends = self.tolerance, self.ends
        for c in separating:
            agent, other = ends[c]
            if sign[c] * (v[other] - v[agent]) <= tol:
                return None  # a contact said to separate does not (a rate of zero slides instead)
        return v


class _Singular(Exception):
    """A pattern whose sliding values are not determined."""


def _solve_small(a: list[list[float]], b: list[float]) -> list[float]:
    """``a x = b`` for a square system of one to three unknowns; raises :class:`_Singular` when
    its condition number (in the 2-norm) exceeds :data:`_MAX_COND`.  Up to two unknowns in
    closed form (the singular values of a 2 x 2 from its norm and determinant, which keeps its
    condition to about ``eps * cond`` of itself); three by numpy, since a determinant of
    cofactors is lost to rounding long before a condition number of 1e12 (at 1e11 it was off
    by 60%)."""
    k = len(b)
    if k == 1:
        if a[0][0] == 0.0:
            raise _Singular
        return [b[0] / a[0][0]]
    if k == 2:
        (p, q), (r, s) = a
        det = p * s - q * r
        frobenius = p * p + q * q + r * r + s * s
        # singular values: s1^2 + s2^2 = |a|_F^2 and s1 s2 = |det|
        if det == 0.0 or frobenius + math.sqrt(
            max(frobenius * frobenius - 4.0 * det * det, 0.0)
        ) > 2.0 * _MAX_COND * abs(det):
            raise _Singular
        return [(b[0] * s - q * b[1]) / det, (p * b[1] - r * b[0]) / det]
    matrix = np.array(a)
    if np.linalg.cond(matrix) > _MAX_COND:
        raise _Singular
    return list(np.linalg.solve(matrix, np.array(b)).tolist())
