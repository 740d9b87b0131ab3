"""Trajectories of sign consensus: piecewise-linear samples of the network state and the
switching instants with the gains in force (the result of :mod:`optcoord.consensus.simulation`).
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.consensus.gains import GainResult
from optcoord.results import Result

__all__ = ["IntervalGains", "SignalHistory", "Trajectory", "interpolate"]

FloatArray = NDArray[np.float64]


class IntervalGains(Sequence[Any]):
    """The gains of each switching interval as sparse (CSR) arrays, read like a tuple.

    An interval whose gains came from links (a :class:`~optcoord.consensus.gain_result.GainResult`
    of :meth:`~optcoord.consensus.gains.GainSynthesizer.synthesize_links`) has its matrix built on
    first access, so a simulation never spends time on matrices nobody reads.
    """

    def __init__(self, items: Sequence[Any]) -> None:
        self._items = list(items)

    def _matrix(self, k: int) -> Any:
        item = self._items[k]
        if isinstance(item, GainResult):
            item = self._items[k] = item.alpha
        return item

    @overload
    def __getitem__(self, k: int) -> Any: ...
    @overload
    def __getitem__(self, k: slice) -> tuple[Any, ...]: ...
    def __getitem__(self, k: int | slice) -> Any:
        if isinstance(k, slice):
            return tuple(self._matrix(i) for i in range(*k.indices(len(self._items))))
        return self._matrix(range(len(self._items))[k])

    def __len__(self) -> int:
        return len(self._items)

    def __repr__(self) -> str:
        return f"IntervalGains({len(self._items)} intervals)"


SIM_STATUSES = ("completed", "gain_failed", "event_limit", "inaccurate")
"""Statuses of a :class:`Trajectory`: only ``completed`` is a
success; ``inaccurate`` is a run to the horizon in which some gains were solved inaccurately
(cvxpy ``optimal_inaccurate``)."""
COMPLETED, GAIN_FAILED, EVENT_LIMIT, INACCURATE = SIM_STATUSES


@dataclass(frozen=True)
class Trajectory(Result):
    """A simulated closed loop.

    Attributes
    ----------
    t : (T,) ndarray
        Breakpoint times (event-driven: x is linear between them) or grid times (fixed step).
    x : (T, N, n) ndarray
        States at ``t``.
    switch_times : (K,) ndarray
        The instants t_k at which gains were chosen.
    alpha : IntervalGains
        K (N, N) CSR arrays, read like a tuple: the gains used on ``[t_k, t_{k+1})``, sparse
        (the links of S(t_k)); ``alpha[k].toarray()`` is the dense matrix of a small network.
    matrix_index : (K,) int ndarray
        Index into the sequence's matrices of S(t_k).
    gain_results : tuple of GainResult
        What the gain rule returned at each instant.
    status, success, message
        ``status`` in :data:`~optcoord.consensus.simulation.SIM_STATUSES`.
    events : int
        Number of events (event-driven) or steps (fixed step).
    """

    STATUSES: ClassVar[tuple[str, ...]] = SIM_STATUSES

    t: FloatArray
    x: FloatArray
    switch_times: FloatArray
    alpha: IntervalGains
    matrix_index: NDArray[np.intp]
    gain_results: tuple[GainResult, ...]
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


_FIRST_RECORD = 1 << 20
"""Bytes of states the first record holds."""


class SignalHistory:
    """Growable piecewise-linear record of one coordinate of all agents.

    ``delayed_readers``: whether delayed links will read it.  The velocities and kinks that
    :meth:`set_velocity` records are read only by them (:meth:`signal`, :meth:`next_kink`),
    so without them it records nothing (slopes then come from differences of samples, and no
    agent has a kink)."""

    def __init__(self, t0: float, x0: FloatArray, *, delayed_readers: bool = True) -> None:
        self.delayed_readers = delayed_readers
        # the first record takes 1 MiB of states (64 samples at least): it grows, and copies
        # what it holds, only in long runs, and the pages not yet written cost nothing
        rows = max(64, _FIRST_RECORD // (8 * max(x0.size, 1)))
        self._t = np.empty(rows)
        self._x = np.empty((rows, x0.size))
        # the velocity from each sample on, if set (recorded only for delayed readers; each
        # new sample's row is NaN until set)
        self._v = np.empty((rows if delayed_readers else 0, x0.size))
        self.size = 0
        self._last = -np.inf  # the last sample's time
        self.max_speed = 0.0  # the largest |velocity| recorded: bounds every delayed slope
        self._velocity = np.zeros(x0.size)
        self._kinks = _Kinks(x0.size)
        self.append(t0, x0)

    def set_velocity(self, t: float, v: FloatArray, agents: NDArray[np.intp] | None = None) -> None:
        """Record the velocities from t (the last sample) on; an agent whose velocity changes
        has a kink at t.  A delayed signal's slope is read from these, not from differences of
        samples: a segment of rounding length (two breakpoints 1e-15 apart) has no usable
        difference.  ``agents``: the only agents whose velocity may have changed since the
        last call (default any), so that only they are compared."""
        if not self.delayed_readers:
            return
        self._v[self.size - 1] = v
        if agents is None:
            changed = np.flatnonzero(np.abs(v - self._velocity) > 1e-10 * (1.0 + np.abs(v)))
            self._velocity = v.copy()
            self.max_speed = max(self.max_speed, float(np.abs(v).max(initial=0.0)))
        else:
            new = v[agents]
            changed = agents[np.abs(new - self._velocity[agents]) > 1e-10 * (1.0 + np.abs(new))]
            self._velocity[agents] = new
            self.max_speed = max(self.max_speed, float(np.abs(new).max(initial=0.0)))
        self._kinks.add(t, changed)

    def next_kink(self, agents: NDArray[np.intp], times: FloatArray) -> FloatArray:
        """For each (agent, time), the first recorded kink strictly after time (inf if none)."""
        after = times + 1e-12 * (1.0 + np.abs(times))
        return self._kinks.first_after(np.asarray(agents, dtype=np.intp), after)

    def step(
        self, x: FloatArray, v: FloatArray, t: float, t_next: float, t_end: float
    ) -> tuple[FloatArray, float]:
        """One segment of an event loop: the state at ``t_next`` (the interval's end
        ``t_end`` when within rounding of it), moving from x at t with velocities v, appended;
        returns that state and its time."""
        if t_end - t_next <= 1e-13 * max(1.0, abs(t_end)):
            t_next = t_end
        if t_next == self._last:  # a segment of rounding length: it replaces the last sample
            x = x + v * (t_next - t)
            self.append(t_next, x)
            return x, t_next
        # the state is computed in its row of the record (v dt + x is x + v dt, bit for bit);
        # the row returned is written again only by a sample at its own time, which replaces it
        row = self._new_row(t_next)
        np.multiply(v, t_next - t, row)
        np.add(row, x, row)
        return row, t_next

    def append(self, t: float, x: FloatArray) -> None:
        """A sample at t (>= the last); at the last sample's time it replaces that sample."""
        if self.size and t == self._last:
            self._x[self.size - 1] = x
        else:
            self._new_row(t)[:] = x

    def _new_row(self, t: float) -> FloatArray:
        """The row of a new sample at t, the record grown when it is full."""
        size = self.size
        if size == self._t.size:  # grow by half: at most a third of the buffer unused
            more = max(64, size // 2)
            self._t = np.concatenate([self._t, np.empty(more)])
            self._x = np.concatenate([self._x, np.empty((more, self._x.shape[1]))])
            if self.delayed_readers:
                self._v = np.concatenate([self._v, np.empty((more, self._x.shape[1]))])
        self._t[size] = self._last = t
        if self.delayed_readers:
            self._v[size] = np.nan
        self.size = size + 1
        return self._x[size]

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
        # the velocity set at the breakpoint, where it was
        recorded = (
            self._v[i, agents]
            if self.delayed_readers
            else np.full(np.broadcast(i, agents).shape, np.nan)
        )
        slope = np.where(~before & np.isfinite(recorded), recorded, slope)
        value = np.where(before, x[0, agents], x[i, agents] + slope * (times - t[i]))
        nxt = np.where(before, t[0], self.next_kink(agents, times))
        return value, slope, nxt


class _Kinks:
    """The kink times of every agent, for vectorised "first kink after s" queries.

    Kinks arrive in time order.  Those up to the last rebuild are held sorted by (agent, time)
    under integer keys ``agent * (M + 1) + rank(time)`` (M distinct times), so one
    :func:`numpy.searchsorted` answers all queries; a kink added since then is later than every
    held one, so the first of them per agent (``pending``) answers the queries the held ones
    cannot (a query past an agent's first pending kink reads its pending list).  A rebuild when
    the pending kinks reach a quarter of the held ones keeps the cost
    O(log) per kink and per query, in place of a Python loop over the queries.
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self.agents: list[NDArray[np.intp]] = []
        self.times: list[FloatArray] = []
        self.pending = np.full(n, np.inf)
        self.pending_lists: dict[int, list[float]] = {}
        self.count_pending = 0
        self.held_keys = np.zeros(0, dtype=np.int64)
        self.held_times = np.zeros(0)
        self.distinct = np.zeros(0)

    def add(self, t: float, agents: NDArray[np.intp]) -> None:
        if agents.size == 0:
            return
        self.agents.append(agents.astype(np.intp))
        self.times.append(np.full(agents.size, t))
        fresh = agents[np.isinf(self.pending[agents])]
        self.pending[fresh] = t
        for a in agents.tolist():
            self.pending_lists.setdefault(a, []).append(t)
        self.count_pending += agents.size
        if self.count_pending > max(1024, self.held_times.size // 4):
            self._rebuild()

    def _rebuild(self) -> None:
        if not self.agents:
            return
        agents, times = np.concatenate(self.agents), np.concatenate(self.times)
        self.agents, self.times = [agents], [times]
        self.distinct = np.unique(times)
        rank = np.searchsorted(self.distinct, times) + 1
        keys = agents.astype(np.int64) * (self.distinct.size + 1) + rank
        order = np.argsort(keys, kind="stable")
        self.held_keys, self.held_times = keys[order], times[order]
        self.pending[:] = np.inf
        self.pending_lists.clear()
        self.count_pending = 0

    def first_after(self, agents: NDArray[np.intp], after: FloatArray) -> FloatArray:
        """The first kink of ``agents[i]`` at a time > ``after[i]`` (inf if none)."""
        out = np.full(agents.size, np.inf)
        if self.held_keys.size:
            width = self.distinct.size + 1
            query = agents.astype(np.int64) * width + np.searchsorted(
                self.distinct, after, side="right"
            )
            at = np.searchsorted(self.held_keys, query, side="right")
            inside = at < self.held_keys.size
            hit = np.zeros(agents.size, dtype=bool)
            hit[inside] = self.held_keys[at[inside]] // width == agents[inside]
            out[hit] = self.held_times[at[hit]]
        pending = self.pending[agents]
        missing = ~np.isfinite(out) & np.isfinite(pending)
        late = missing & (pending > after)
        out[late] = pending[late]
        for i in np.flatnonzero(missing & ~late):  # past the agent's first pending kink
            later = self.pending_lists[int(agents[i])]
            k = bisect.bisect_right(later, float(after[i]))
            out[i] = later[k] if k < len(later) else np.inf
        return out
