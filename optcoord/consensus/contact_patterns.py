"""The sliding convention of :mod:`optcoord.consensus.contacts` for a small group, by
enumerating its sign patterns: exact, and a fraction of the MILP's cost.

Every contact c either separates upwards (``d_c > 0``, ``s_c = +1``), downwards (``d_c < 0``,
``s_c = -1``) or slides (``d_c = 0``, ``s_c`` in [-1, 1]).  With the pattern fixed, the
velocities solve a square linear system - ``v = e + G s`` and ``d_S = 0`` on the sliding
contacts S, the unknowns being v and ``s_S`` - and the pattern is consistent when its sliding
values lie in [-1, 1] and every separating contact separates the way it says.  When exactly
one pattern is consistent its velocities are the convention's (the MILP's least separation
and least motion choose among consistent answers, and there is only one); in 3,000 random
groups with non-singular systems there never were two.  A singular system, or two consistent
answers, returns None: the caller then solves the MILP, so this path is never a guess.
"""

from __future__ import annotations

import functools
import itertools

import numpy as np
from numpy.typing import NDArray

from optcoord.consensus.contact_surface import Contact

__all__ = [
    "MAX_CONTACTS",
    "Singular",
    "enumerated_velocities",
    "every_pattern",
    "group_bound",
    "pattern_answers",
    "pattern_system",
    "pattern_velocities",
    "plausible",
]

FloatArray = NDArray[np.float64]

MAX_CONTACTS = 3
"""Groups with at most this many contacts are enumerated (3**3 = 27 patterns)."""


def group_bound(contacts: list[Contact], unit: float = 1.0) -> float:
    """``4 (1 + the group's gains and |slopes|) + 1``, its numbers divided by ``unit``: a bound
    on every rate in the group (the MILP's big-M), and 1e-12 of it the rate that counts as zero
    in the enumeration."""
    return 4.0 * (1.0 + sum((c.gain + c.gain_back + abs(c.slope)) / unit for c in contacts)) + 1.0


def enumerated_velocities(
    external: FloatArray, contacts: list[Contact], tolerance: float, *, apart: bool = False
) -> tuple[FloatArray, NDArray[np.int8]] | None:
    """The velocities of the convention and the consistent sign pattern (+1, -1, 0 per
    contact), or None when a pattern that :func:`plausible` keeps is singular, or a tie remains.

    ``tolerance`` is the rate that counts as zero, in the units of ``external``.  ``apart``:
    the group is known not to move as one (every contact sliding is inconsistent), so that
    pattern's system - singular on a cycle of surfaces - is no reason to give up."""
    every = every_pattern(len(contacts))
    kept = every[plausible(external, contacts, every)]  # typically a few of the 3**p
    signs, velocities, singular = pattern_answers(external, contacts, tolerance, kept)
    if apart:
        singular = singular[singular.any(axis=1)]
    if singular.size:
        return None
    if not len(velocities):
        return None
    if not np.allclose(velocities, velocities[0], rtol=0, atol=tolerance):
        return None  # two consistent answers: the MILP's least separation decides
    return velocities[-1], signs[-1]


@functools.cache
def every_pattern(p: int) -> NDArray[np.int8]:
    """The ``3**p`` sign patterns of p contacts (rows of +1, -1, 0), grouped by sliding set:
    the sets in the order of ``itertools.product((False, True))``, the sides of the others in
    that of ``itertools.product((1, -1))``.  Read-only (shared between calls)."""
    rows = []
    for mask in itertools.product((False, True), repeat=p):
        sliding = np.array(mask, dtype=bool)
        for sides in itertools.product((1, -1), repeat=p - int(sliding.sum())):
            row = np.zeros(p, dtype=np.int8)
            row[~sliding] = sides
            rows.append(row)
    out = np.array(rows, dtype=np.int8).reshape(-1, p)
    out.flags.writeable = False
    return out


def pattern_answers(
    external: FloatArray,
    contacts: list[Contact],
    tolerance: float,
    patterns: NDArray[np.int8] | None = None,
) -> tuple[NDArray[np.int8], FloatArray, NDArray[np.int8]]:
    """The sign patterns of a group solved, by sliding set: the consistent patterns (rows),
    their velocities (rows), and the patterns whose sliding values are not determined.

    ``patterns`` (rows, in the order of :func:`every_pattern`) are those to solve; default all
    ``3**p``.  The patterns that slide on the same contacts S share one system ``D_S G_S``; it
    is solved once for all the sides of the others given (:func:`pattern_velocities` one by
    one).  A pattern is consistent when its sliding values lie in [-1, 1] (to ``1e-12``) and
    every other contact separates its way faster than ``tolerance``."""
    g, d, q = pattern_system(external, contacts)
    p = len(contacts)
    chosen = every_pattern(p) if patterns is None else patterns
    kept: list[NDArray[np.int8]] = []
    moving: list[FloatArray] = []
    singular: list[NDArray[np.int8]] = []
    slides = chosen == 0
    for at in _runs(slides):
        sliding = slides[at[0]]
        signs = chosen[at]
        v = external[:, None] + g[:, ~sliding] @ signs[:, ~sliding].T.astype(np.float64)
        ok = np.ones(len(signs), dtype=bool)
        if sliding.any():
            system = d[sliding] @ g[:, sliding]
            if np.linalg.cond(system) > 1e12:
                singular.append(signs)
                continue
            free = np.linalg.solve(system, -(d[sliding] @ v + q[sliding, None]))
            ok &= np.all(np.abs(free) <= 1.0 + 1e-12, axis=0)
            v = v + g[:, sliding] @ free
        rate = d[~sliding] @ v + q[~sliding, None]
        ok &= np.all(signs[:, ~sliding].T * rate > tolerance, axis=0)
        kept.append(signs[ok])
        moving.append(v.T[ok])
    m = external.size
    return (
        np.concatenate(kept) if kept else np.zeros((0, p), np.int8),
        np.concatenate(moving) if moving else np.zeros((0, m)),
        np.concatenate(singular) if singular else np.zeros((0, p), np.int8),
    )


def pattern_system(
    external: FloatArray, contacts: list[Contact]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The linear data of a group: ``G`` (m, p) with ``v = e + G s``, and ``D`` (p, m), ``q``
    (p,) with the rates apart ``d = D v + q``."""
    m, p = external.size, len(contacts)
    g = np.zeros((m, p))
    d = np.zeros((p, m))
    q = np.zeros(p)
    for c, con in enumerate(contacts):
        g[con.agent, c] += con.gain
        d[c, con.agent] -= 1.0
        if con.other >= 0:
            g[con.other, c] -= con.gain_back
            d[c, con.other] += 1.0
        else:
            q[c] = con.slope
    return g, d, q


def _runs(slides: NDArray[np.bool_]) -> list[NDArray[np.intp]]:
    """The rows of ``slides`` in runs of one sliding set (consecutive, as
    :func:`every_pattern` orders them)."""
    if not len(slides):
        return []
    change = np.flatnonzero(np.any(slides[1:] != slides[:-1], axis=1)) + 1
    return np.split(np.arange(len(slides)), change)


class Singular(Exception):
    """A pattern whose sliding values are not determined (a singular system)."""


def pattern_velocities(
    external: FloatArray,
    g: FloatArray,
    d: FloatArray,
    q: FloatArray,
    sign: NDArray[np.int8],
    tolerance: float,
) -> FloatArray | None:
    """The velocities of one pattern; None when it is inconsistent.  Raises
    :class:`Singular` when its sliding values are not determined."""
    sliding = sign == 0
    fixed = np.where(sliding, 0.0, sign.astype(np.float64))
    base = external + g @ fixed
    s = fixed.copy()
    if sliding.any():
        system = d[sliding] @ g[:, sliding]
        rhs = -(d[sliding] @ base + q[sliding])
        if np.linalg.cond(system) > 1e12:
            raise Singular
        free = np.linalg.solve(system, rhs)
        if np.any(np.abs(free) > 1.0 + 1e-12):
            return None
        s[sliding] = free
    v = external + g @ s
    rate = d @ v + q
    apart = ~sliding
    if np.any(sign[apart] * rate[apart] <= tolerance):
        return None  # a contact said to separate does not (a rate of zero slides instead)
    return v


def plausible(
    external: FloatArray, contacts: list[Contact], patterns: NDArray[np.int8]
) -> NDArray[np.bool_]:
    """Which sign patterns (rows of +1, -1, 0 per contact) a necessary condition does not rule
    out, all at once.

    With a pattern fixed, agent a's velocity lies in ``[r_a - g_a, r_a + g_a]`` (``r_a`` its
    constant and separating terms, ``g_a`` the gains of its sliding contacts: its own Filippov
    interval).  A sliding contact needs its two sides' intervals (a signal's: its slope) to
    meet, and a contact separating upwards needs the far side's interval to reach above the
    near side's lowest point (downwards alike), each to rounding of the group's numbers
    (``1e-12`` of their sum).  What is ruled out is inconsistent; what remains still has to be
    solved."""
    g, _, _ = pattern_system(external, contacts)
    sliding = patterns == 0
    centre = external + patterns.astype(np.float64) @ g.T  # a sliding contact's term is 0
    reach = sliding.astype(np.float64) @ np.abs(g).T
    low, high = centre - reach, centre + reach
    rounding = 1e-12 * (
        float(np.abs(external).sum()) + float(np.abs(g).sum())
        + sum(abs(c.slope) for c in contacts)
    )  # fmt: skip
    keep = np.ones(len(patterns), dtype=bool)
    for c, con in enumerate(contacts):
        near_low, near_high = low[:, con.agent], high[:, con.agent]
        if con.other >= 0:
            far_low, far_high = low[:, con.other], high[:, con.other]
        else:
            far_low = far_high = np.full(len(patterns), con.slope)
        side = patterns[:, c]
        meet = np.maximum(near_low, far_low) <= np.minimum(near_high, far_high) + rounding
        up, down = far_high >= near_low - rounding, far_low <= near_high + rounding
        keep &= np.where(side == 0, meet, np.where(side > 0, up, down))
    return keep
