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

import itertools

import numpy as np
from numpy.typing import NDArray

from optcoord.consensus.contact_surface import Contact

__all__ = [
    "MAX_CONTACTS",
    "Singular",
    "enumerated_velocities",
    "pattern_system",
    "pattern_velocities",
]

FloatArray = NDArray[np.float64]

MAX_CONTACTS = 3
"""Groups with at most this many contacts are enumerated (3**3 = 27 patterns)."""


def enumerated_velocities(
    external: FloatArray, contacts: list[Contact], tolerance: float
) -> tuple[FloatArray, NDArray[np.int8]] | None:
    """The velocities of the convention and the consistent sign pattern (+1, -1, 0 per
    contact), or None when a pattern is singular or a tie remains.

    ``tolerance`` is the rate that counts as zero, in the units of ``external``."""
    g, d, q = pattern_system(external, contacts)
    found: FloatArray | None = None
    chosen: NDArray[np.int8] | None = None
    for pattern in itertools.product((1, -1, 0), repeat=len(contacts)):
        try:
            velocities = pattern_velocities(external, g, d, q, np.asarray(pattern), tolerance)
        except Singular:
            return None
        if velocities is None:
            continue
        if found is not None and not np.allclose(velocities, found, rtol=0, atol=tolerance):
            return None  # two consistent answers: the MILP's least separation decides
        found, chosen = velocities, np.asarray(pattern, dtype=np.int8)
    return None if found is None or chosen is None else (found, chosen)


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


class Singular(Exception):
    """A pattern whose sliding values are not determined (a singular system)."""


def pattern_velocities(
    external: FloatArray,
    g: FloatArray,
    d: FloatArray,
    q: FloatArray,
    sign: NDArray[np.int_],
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
