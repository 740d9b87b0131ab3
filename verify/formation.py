"""Checks of a formation of robots (report Sec. 6.1): the shape reached, and the robots kept
apart.

Plain arrays in: the points the law drives (off-centre points, or positions), the shape's
offsets in the formation's frame and the frame's direction; the robots' positions over time.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from verify.inputs import InvalidInput
from verify.verdict import Verdict

__all__ = ["check_separation", "check_shape", "shape_error"]

FloatArray = NDArray[np.float64]


def shape_error(
    points: ArrayLike, offsets: ArrayLike, heading: float, *, anchored: bool = False
) -> float:
    """``max_i |r_i - mean_j r_j|`` with ``r_i = p_i - R(heading) a_i``: how far the points are
    from the shape placed anywhere (the shape up to a common translation); ``anchored``:
    ``max_i |r_i|``, the points given relative to the shape's origin (a leader).

    Examples
    --------
    >>> square = [[1, 0], [0, 1], [-1, 0], [0, -1]]
    >>> shape_error([[5, 2], [4, 3], [3, 2], [4, 1]], square, 0.0)
    0.0
    >>> round(shape_error([[2, 5], [1, 4], [2, 3], [3, 4]], square, np.pi / 2), 12)
    0.0
    """
    p = np.asarray(points, dtype=np.float64)
    a = np.asarray(offsets, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or a.shape != p.shape:
        raise InvalidInput(f"points and offsets: expected two (N, 2), got {p.shape}, {a.shape}")
    if not (np.isfinite(p).all() and np.isfinite(a).all() and np.isfinite(heading)):
        raise InvalidInput("points, offsets and heading must be finite")
    c, s = np.cos(heading), np.sin(heading)
    placed = np.column_stack([c * a[:, 0] - s * a[:, 1], s * a[:, 0] + c * a[:, 1]])
    r = p - placed
    return float(np.linalg.norm(r if anchored else r - r.mean(axis=0), axis=1).max())


def check_shape(
    points: ArrayLike,
    offsets: ArrayLike,
    heading: float,
    *,
    tolerance: float,
    anchored: bool = False,
) -> Verdict:
    """The points form the shape (up to a translation, unless ``anchored``) within
    ``tolerance`` (:func:`shape_error`)."""
    if not tolerance > 0:
        raise InvalidInput(f"tolerance: expected a number > 0, got {tolerance}")
    err = shape_error(points, offsets, heading, anchored=anchored)
    holds = err <= tolerance
    return Verdict(
        "formation shape",
        holds,
        float(tolerance - err),
        tolerance,
        {"shape_error": err} if holds else None,
        None if holds else {"shape_error": err},
        f"largest deviation from the shape {err:.3g} (tolerance {tolerance:g})",
    )


def check_separation(t: ArrayLike, positions: ArrayLike, *, distance: float) -> Verdict:
    """Every two robots farther apart than ``distance`` at every sample.

    Parameters
    ----------
    t : (T,) array_like
    positions : (T, N, 2) array_like
        The robots' centres.
    distance : float
        The least distance allowed (for example the robots' diameter).
    """
    ts = np.asarray(t, dtype=np.float64)
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 3 or p.shape[2] != 2 or p.shape[0] != ts.size or not np.isfinite(p).all():
        raise InvalidInput(f"positions: expected finite ({ts.size}, N, 2), got {p.shape}")
    n = p.shape[1]
    name = "robots kept apart"
    if n < 2:
        why = "one robot: no pair to keep apart"
        return Verdict(name, True, None, distance, {"robots": n}, None, why, no_margin=why)
    i, j = np.triu_indices(n, 1)
    gaps = np.linalg.norm(p[:, i] - p[:, j], axis=2)  # (T, pairs)
    k, pair = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
    least = float(gaps[k, pair])
    holds = least > distance
    where = {
        "time": float(ts[k]),
        "robots": [int(i[pair]), int(j[pair])],
        "distance": least,
    }
    return Verdict(
        name,
        holds,
        least - distance,
        distance,
        where if holds else None,
        None if holds else where,
        f"closest approach {least:.4g} (robots {i[pair]} and {j[pair]} at t = {ts[k]:g}); "
        f"{'above' if holds else 'not above'} {distance:g}",
    )
