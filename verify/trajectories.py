"""Reading sampled trajectories: the checkers' one interpolation routine.

Written here, not imported, so that the checkers share no code with optcoord's simulator.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["interpolate", "interpolate_agents"]


def interpolate(
    t: NDArray[np.float64], x: NDArray[np.float64], q: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Piecewise-linear x (T, ...) at times q (any shape): shape ``q.shape + x.shape[1:]``.

    Constant before t[0] and after t[-1]; at a repeated sample time the later sample wins.

    Examples
    --------
    >>> t = np.array([0.0, 1.0, 2.0]); x = np.array([[0.0], [2.0], [2.0]])
    >>> interpolate(t, x, np.array([0.25, 1.5, 3.0])).ravel().tolist()
    [0.5, 2.0, 2.0]
    """
    flat = np.asarray(q, dtype=np.float64).ravel()
    i = np.clip(np.searchsorted(t, flat, side="right") - 1, 0, t.size - 1)
    j = np.minimum(i + 1, t.size - 1)
    span = np.where(t[j] > t[i], t[j] - t[i], 1.0)
    w = np.clip(np.where(t[j] > t[i], (flat - t[i]) / span, 0.0), 0.0, 1.0)
    w = w.reshape(-1, *([1] * (x.ndim - 1)))
    return (x[i] + w * (x[j] - x[i])).reshape(*np.shape(q), *x.shape[1:])


def interpolate_agents(
    t: NDArray[np.float64],
    x: NDArray[np.float64],
    q: NDArray[np.float64],
    agents: NDArray[np.intp],
) -> NDArray[np.float64]:
    """One agent's state per query: ``x[:, agents[e]]`` at time ``q[e]``, shape
    ``q.shape + x.shape[2:]``, by the rules of :func:`interpolate` (``q`` and ``agents``
    broadcast together).  Memory O(queries), never T x N.

    Examples
    --------
    >>> t = np.array([0.0, 1.0]); x = np.array([[[0.0], [4.0]], [[2.0], [4.0]]])
    >>> interpolate_agents(t, x, np.array([0.5, 0.5]), np.array([0, 1])).ravel().tolist()
    [1.0, 4.0]
    """
    times, who = np.broadcast_arrays(np.asarray(q, dtype=np.float64), np.asarray(agents))
    i = np.clip(np.searchsorted(t, times, side="right") - 1, 0, t.size - 1)
    j = np.minimum(i + 1, t.size - 1)
    span = np.where(t[j] > t[i], t[j] - t[i], 1.0)
    w = np.clip(np.where(t[j] > t[i], (times - t[i]) / span, 0.0), 0.0, 1.0)
    w = w.reshape(*w.shape, *([1] * (x.ndim - 2)))
    start = x[i, who]
    return np.asarray(start + w * (x[j, who] - start), dtype=np.float64)
