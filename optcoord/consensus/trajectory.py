"""Trajectories of sign consensus: piecewise-linear samples of the network state and the
switching instants with the gains in force (the result of :mod:`optcoord.consensus.simulation`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.consensus.gains import GainResult

__all__ = ["Trajectory", "interpolate"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Trajectory:
    """A simulated closed loop.

    Attributes
    ----------
    t : (T,) ndarray
        Breakpoint times (event-driven: x is linear between them) or grid times (fixed step).
    x : (T, N, n) ndarray
        States at ``t``.
    switch_times : (K,) ndarray
        The instants t_k at which gains were chosen.
    alpha : (K, N, N) ndarray
        Gains used on ``[t_k, t_{k+1})``.
    matrix_index : (K,) int ndarray
        Index into the sequence's matrices of S(t_k).
    gain_results : tuple of GainResult
        What the gain rule returned at each instant.
    status, success, message
        ``status`` in :data:`SIM_STATUSES`.
    events : int
        Number of events (event-driven) or steps (fixed step).
    """

    t: FloatArray
    x: FloatArray
    switch_times: FloatArray
    alpha: FloatArray
    matrix_index: NDArray[np.intp]
    gain_results: tuple[GainResult, ...]
    status: str
    success: bool
    message: str
    events: int
    horizon: float
    method: str = "event"

    def at(self, times: ArrayLike) -> FloatArray:
        """States at arbitrary times by linear interpolation; before t[0], x[0]."""
        return interpolate(self.t, self.x, times)

    @property
    def spread(self) -> FloatArray:
        """(T, n): ``max_l x_l - min_l x_l`` per coordinate."""
        return np.asarray(self.x.max(axis=1) - self.x.min(axis=1), dtype=np.float64)


def interpolate(t: FloatArray, x: FloatArray, times: ArrayLike) -> FloatArray:
    """Piecewise-linear interpolation of samples ``x`` (T, ...) at ``times``; constant outside."""
    q = np.atleast_1d(np.asarray(times, dtype=np.float64))
    i = np.clip(np.searchsorted(t, q, side="right") - 1, 0, len(t) - 1)
    j = np.minimum(i + 1, len(t) - 1)
    span = t[j] - t[i]
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.where(span > 0, (q - t[i]) / span, 0.0)
    w = np.clip(w, 0.0, 1.0)
    shape = (-1,) + (1,) * (x.ndim - 1)
    return np.asarray(x[i] + w.reshape(shape) * (x[j] - x[i]), dtype=np.float64)
