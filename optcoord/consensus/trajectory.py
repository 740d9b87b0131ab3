"""Trajectories of sign consensus: piecewise-linear samples of the network state and the
switching instants with the gains in force (the result of :mod:`optcoord.consensus.simulation`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.consensus.gains import GainResult

__all__ = ["SignalHistory", "Trajectory", "interpolate"]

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


class SignalHistory:
    """Growable piecewise-linear record of one coordinate of all agents."""

    def __init__(self, t0: float, x0: FloatArray) -> None:
        self._t = np.empty(64)
        self._x = np.empty((64, x0.size))
        self.size = 0
        self.max_speed = 0.0  # the largest |velocity| recorded: bounds every delayed slope
        self._velocity = np.zeros(x0.size)
        self._kinks: list[list[float]] = [[] for _ in range(x0.size)]
        self._kink_arrays: list[FloatArray | None] = [None] * x0.size
        self.append(t0, x0)

    def set_velocity(self, t: float, v: FloatArray) -> None:
        """Record the velocities from t on; an agent whose velocity changes has a kink at t."""
        changed = np.flatnonzero(np.abs(v - self._velocity) > 1e-10 * (1.0 + np.abs(v)))
        for a in changed:
            self._kinks[a].append(t)
            self._kink_arrays[a] = None
        self._velocity = v.copy()
        self.max_speed = max(self.max_speed, float(np.abs(v).max(initial=0.0)))

    def next_kink(self, agents: NDArray[np.intp], times: FloatArray) -> FloatArray:
        """For each (agent, time), the first recorded kink strictly after time (inf if none)."""
        out = np.full(times.size, np.inf)
        for i, (a, s) in enumerate(zip(agents, times, strict=True)):
            arr = self._kink_arrays[a]
            if arr is None:
                arr = self._kink_arrays[a] = np.asarray(self._kinks[a])
            k = np.searchsorted(arr, s + 1e-12 * (1.0 + abs(s)), side="right")
            if k < arr.size:
                out[i] = arr[k]
        return out

    def append(self, t: float, x: FloatArray) -> None:
        if self.size and t == self._t[self.size - 1]:
            self._x[self.size - 1] = x
            return
        if self.size == self._t.size:
            self._t = np.concatenate([self._t, np.empty(self._t.size)])
            self._x = np.concatenate([self._x, np.empty_like(self._x)])
        self._t[self.size] = t
        self._x[self.size] = x
        self.size += 1

    @property
    def t(self) -> FloatArray:
        return self._t[: self.size]

    @property
    def x(self) -> FloatArray:
        return self._x[: self.size]

    def signal(
        self, agents: NDArray[np.intp], times: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Value, right slope and next breakpoint time of ``x_agents`` at ``times`` (past)."""
        t, x = self.t, self.x
        # a time within rounding of a breakpoint is at the breakpoint (t_k - tau + tau != t_k)
        eps = 1e-12 * (1.0 + np.abs(times))
        i = np.searchsorted(t, times + eps, side="right") - 1
        before = i < 0
        i = np.clip(i, 0, t.size - 1)
        j = np.minimum(i + 1, t.size - 1)
        span = t[j] - t[i]
        has_next = j > i
        slope = np.where(
            has_next & ~before, (x[j, agents] - x[i, agents]) / np.where(has_next, span, 1.0), 0.0
        )
        value = np.where(before, x[0, agents], x[i, agents] + slope * (times - t[i]))
        nxt = np.where(before, t[0], self.next_kink(agents, times))
        return value, slope, nxt
