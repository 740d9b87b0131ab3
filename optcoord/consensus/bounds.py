"""The bounds of Theorems 1 and 2 (report (13)-(15) and (17)-(19)) on an agent's total gain.

At each switching instant every agent l classifies itself against the values it has of its
neighbours N_l (``x_j(t_k - tau_lj)``; no delay under Theorem 1) and gets a bound B_l on its
total gain:

====  =====================================  =============================================
case  condition                              bound B_l (report (13)-(15); (17)-(19))
====  =====================================  =============================================
1     x_l = max_N x_j = min_N x_j            none: any bounded positive value
2     x_l >= max_N x_j                       (x_l - min_N x_j) / D
3     x_l <= min_N x_j                       (max_N x_j - x_l) / D
4     min_N x_j < x_l < max_N x_j            min(max_N x_j - x_l, x_l - min_N x_j) / D
====  =====================================  =============================================

with ``D = c_upper`` (Theorem 1) or ``D = max(c_upper, r)`` (Theorem 2).  For vector states
(one sign per coordinate, report (57)-(58)) B_l is the minimum over the coordinates that are
not in case 1.  An agent with no neighbours has bound 0.  The independent checker of the same
inequalities is :func:`verify.gain_conditions.check_gain_conditions`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "CASES",
    "THEOREMS",
    "every_coordinate",
    "link_bounds",
    "link_snap_ties",
    "snap_ties",
    "theorem_bounds",
]

FloatArray = NDArray[np.float64]

THEOREMS = (1, 2)
"""The theorems whose bounds :func:`theorem_bounds` computes (1: no delay, 2: delays)."""

CASE_NO_NEIGHBOURS, CASE_EQUAL, CASE_ABOVE, CASE_BELOW, CASE_BETWEEN = 0, 1, 2, 3, 4
CASES = {
    0: "no neighbours",
    1: "equal to all neighbours",
    2: "at or above all neighbours",
    3: "at or below all neighbours",
    4: "between neighbours",
}


def snap_ties(x: FloatArray, seen: FloatArray, tolerance: float) -> FloatArray:
    """Neighbour values within ``tolerance * (1 + max |x|)`` of the agent's own are taken as
    equal to it (the exact simulation meets agents up to rounding).  Dense (N, N, n) form of
    :func:`link_snap_ties`."""
    dims = x.shape[1]
    own = np.broadcast_to(x[:, None, :], seen.shape).reshape(-1, dims)
    return link_snap_ties(own, seen.reshape(-1, dims), tolerance, x).reshape(seen.shape)


def link_snap_ties(
    own: FloatArray, seen: FloatArray, tolerance: float, x: FloatArray
) -> FloatArray:
    """:func:`snap_ties` on link arrays: ``own`` (E, n) the receivers' values, ``seen`` (E, n)
    what they have of their senders, ``x`` (N, n) all states (for the scale)."""
    return np.where(link_ties(own, seen, tolerance, x), own, seen)


def link_ties(
    own: FloatArray, seen: FloatArray, tolerance: float, x: FloatArray
) -> NDArray[np.bool_]:
    """Where a neighbour value counts as equal to the agent's own: within
    ``tolerance * (1 + max |x|)`` (the test of :func:`link_snap_ties`)."""
    scale = tolerance * (1.0 + float(np.abs(x).max(initial=0.0)))
    return np.asarray(np.abs(seen - own) <= scale)


def theorem_bounds(
    x: FloatArray, seen: FloatArray, links: NDArray[np.bool_], denominator: float
) -> tuple[FloatArray, NDArray[np.int8]]:
    """Each agent's bound B_l on its total gain and its case per coordinate.

    Parameters
    ----------
    x : (N, n) ndarray
        ``x_l(t_k)``.
    seen : (N, N, n) ndarray
        ``seen[l, j] = x_j(t_k - tau_lj)``, the value agent l has of agent j.
    links : (N, N) bool ndarray
        ``links[l, j]``: j is a neighbour of l in S(t_k) (diagonal False).
    denominator : float
        ``c_upper`` (Theorem 1) or ``max(c_upper, r)`` (Theorem 2).

    Returns
    -------
    bound : (N,) ndarray
        ``inf`` when every coordinate is in case 1; 0 for an agent without neighbours.
    cases : (N, n) int8 ndarray
        Case 0-4 of the module table, per coordinate.

    The dense form of :func:`link_bounds`, which does the work on the links alone.
    """
    receivers, senders = np.nonzero(links)
    indptr = np.concatenate([[0], np.cumsum(np.count_nonzero(links, axis=1))])
    return link_bounds(x, indptr, seen[receivers, senders], denominator)


def every_coordinate(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``mask.all(axis=1)`` of an (N, n) mask; a view of its column when n = 1."""
    if mask.shape[1] == 1:
        return mask[:, 0]
    return np.asarray(mask.all(axis=1))


def link_bounds(
    x: FloatArray,
    indptr: NDArray[np.intp],
    seen: FloatArray,
    denominator: float,
    degree: NDArray[np.intp] | None = None,
) -> tuple[FloatArray, NDArray[np.int8]]:
    """:func:`theorem_bounds` on the links alone (CSR order): O(links), never N x N.

    Parameters
    ----------
    x : (N, n) ndarray
        ``x_l(t_k)``.
    indptr : (N + 1,) int ndarray
        Agent l's links are ``indptr[l]:indptr[l + 1]`` (the CSR row pointer of S(t_k)
        without its diagonal).
    seen : (E, n) ndarray
        For each link, the value its receiver has of its sender, ``x_j(t_k - tau_lj)``.
    denominator : float
        As in :func:`theorem_bounds`.
    degree : (N,) int ndarray, optional
        ``np.diff(indptr)``, when the caller has it.
    """
    degree = np.diff(indptr) if degree is None else degree
    has = degree > 0
    if has.all():
        high = np.maximum.reduceat(seen, indptr[:-1], axis=0)
        low = np.minimum.reduceat(seen, indptr[:-1], axis=0)
    else:  # reduceat cannot take empty rows: fill the agents that have neighbours
        high = np.full(x.shape, -np.inf)
        low = np.full(x.shape, np.inf)
        if seen.shape[0]:
            starts = indptr[:-1][has]
            high[has] = np.maximum.reduceat(seen, starts, axis=0)
            low[has] = np.minimum.reduceat(seen, starts, axis=0)
    # at/below-or-at the neighbours; both at once is case 1 (low <= high), neither case 4
    at_top, at_bottom = x >= high, x <= low
    up, down = high - x, x - low  # finite, or -inf without neighbours (never nan)
    per = np.where(
        at_top,
        np.where(at_bottom, np.inf, down),  # case 1, case 2
        np.where(at_bottom, up, np.minimum(up, down)),  # case 3, case 4
    )
    # case numbers without a select: 4 - 2 [at top] - [at bottom] gives 1, 2, 3, 4
    cases = (4 - 2 * at_top.astype(np.int8) - at_bottom).astype(np.int8)
    bound = (per[:, 0] if per.shape[1] == 1 else per.min(axis=1, initial=np.inf)) / denominator
    if not has.all():
        cases[~has] = CASE_NO_NEIGHBOURS
        bound[~has] = 0.0
    return bound, cases
