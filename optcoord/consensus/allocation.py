"""Distributing an agent's total gain over its links (the objectives of
:mod:`optcoord.consensus.gains`).

Two exact closed forms, vectorised over agents with per-agent padded link arrays:
the max-min fair (water-filling) allocation of ``balanced`` and the fractional knapsack of
``fastest``.  The same two problems as linear programs are :mod:`optcoord.consensus.link_lp`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["greedy_fill_links", "water_fill_links"]

FloatArray = NDArray[np.float64]


def _padded(
    indptr: NDArray[np.intp], *arrays: FloatArray
) -> tuple[NDArray[np.bool_], list[FloatArray]]:
    """Per-agent padded copies (N, D) of link arrays (E,) in CSR order, D = the largest
    degree; ``used[l, d]`` marks the slots that hold a link."""
    degree = np.diff(indptr)
    n = degree.size
    width = max(int(degree.max()) if n else 0, 1)
    rows = np.repeat(np.arange(n), degree)
    slot = np.arange(rows.size) - indptr[rows]
    used = np.zeros((n, width), dtype=bool)
    used[rows, slot] = True
    out = []
    for arr in arrays:
        pad = np.zeros((n, width))
        pad[rows, slot] = arr
        out.append(pad)
    return used, out


def water_fill_links(
    lower: FloatArray,
    upper: FloatArray,
    weights: FloatArray,
    budget: FloatArray,
    indptr: NDArray[np.intp],
) -> FloatArray:
    """Exact max-min fair allocation ``alpha = clip(t w, lower, upper)`` with sum = budget, on
    link arrays (E,) in CSR order (agent l's links are ``indptr[l]:indptr[l + 1]``); returns
    the gains of the links, O(N D) memory.

    ``f(t) = sum_j clip(t w_j, lo_j, hi_j)`` is piecewise linear with breakpoints lo/w, hi/w;
    it is evaluated at every breakpoint and inverted on the right segment.
    """
    used, (lo, hi, w) = _padded(indptr, lower, upper, weights)
    w = np.where(used, w, 1.0)
    breaks = np.sort(np.concatenate([lo / w, hi / w], axis=1), axis=1)  # (N, 2D)
    f = np.clip(breaks[:, :, None] * w[:, None, :], lo[:, None, :], hi[:, None, :]).sum(axis=2)
    target = budget[:, None]
    first = np.argmax(f >= target - 1e-15 * np.abs(target), axis=1)
    reach = f[:, -1] >= target[:, 0]
    rows = np.arange(breaks.shape[0])
    b_hi, f_hi = breaks[rows, first], f[rows, first]
    prev = np.maximum(first - 1, 0)
    b_lo, f_lo = breaks[rows, prev], f[rows, prev]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(f_hi > f_lo, b_lo + (budget - f_lo) * (b_hi - b_lo) / (f_hi - f_lo), b_hi)
    t = np.where(reach, t, np.inf)
    alloc = np.where(np.isfinite(t)[:, None], np.clip(t[:, None] * w, lo, hi), hi)
    return np.asarray(alloc[used], dtype=np.float64)


def greedy_fill_links(
    lower: FloatArray,
    upper: FloatArray,
    weights: FloatArray,
    budget: FloatArray,
    indptr: NDArray[np.intp],
) -> FloatArray:
    """Exact maximiser of ``sum w alpha`` (a fractional knapsack) on link arrays (E,) in CSR
    order: lower bounds first, then the remaining budget to the heaviest links in turn, each up
    to its cap."""
    used, (lo, hi, w) = _padded(indptr, lower, upper, weights)
    w = np.where(used, w, 0.0)
    order = np.argsort(-w, axis=1, kind="stable")
    lo_s, room = np.take_along_axis(lo, order, 1), np.take_along_axis(hi - lo, order, 1)
    left = (budget - lo.sum(axis=1))[:, None]
    before = np.cumsum(room, axis=1) - room
    fill = np.clip(left - before, 0.0, room)
    alloc = np.empty_like(lo)
    np.put_along_axis(alloc, order, lo_s + fill, axis=1)
    return np.asarray(alloc[used], dtype=np.float64)
