"""Hybrid simulation of sign consensus with switching topologies and delays (report (12), (16)).

``x_l' = sum_j alpha_lj sgn(x_j(t - tau_lj) - x_l(t))``, with the gains ``alpha`` held on each
``[t_k, t_{k+1})`` and chosen at ``t_k`` by a gain rule (a
:class:`~optcoord.consensus.gains.GainSynthesizer` or any callable returning a
:class:`~optcoord.consensus.gains.GainResult`).

**Event-driven (exact).**  Between events every velocity is constant, so trajectories are
piecewise linear and the next event is found in closed form: an agent meeting the (delayed)
value of a neighbour it listens to, a breakpoint of a delayed signal (a corner of x_j reaching
agent l after tau_lj), or a switching instant.  At a contact the sliding convention of
:mod:`optcoord.consensus.contacts` decides the velocities.  Coordinates of vector states are
independent given the gains and are simulated one by one, then merged on the union of their
breakpoints (exact, as each is linear between its own).

**History.**  ``x_j(s)`` for ``s < t0`` is ``x_j(t0)`` (a constant initial history).

**Fixed step.**  :func:`simulate_fixed_step` is explicit Euler with ``sgn(0) = 0`` literally
and linear interpolation of its own history for delays: a plain cross-check, which chatters
where the event-driven simulation slides.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components

from optcoord import limits
from optcoord.consensus.contacts import Contact, contact_velocities
from optcoord.consensus.gains import GainResult
from optcoord.consensus.trajectory import SignalHistory, Trajectory, interpolate
from optcoord.errors import DimensionError
from optcoord.model.network import SwitchingSequence

__all__ = [
    "SIM_STATUSES",
    "simulate_event_driven",
    "simulate_fixed_step",
    "simulate_linear_consensus",
]

FloatArray = NDArray[np.float64]
GainRule = Callable[[int, float, FloatArray, FloatArray], GainResult]

COMPLETED, GAIN_FAILED, EVENT_LIMIT, INACCURATE = (
    "completed",
    "gain_failed",
    "event_limit",
    "inaccurate",
)
SIM_STATUSES = (COMPLETED, GAIN_FAILED, EVENT_LIMIT, INACCURATE)
"""Statuses of a :class:`~optcoord.consensus.trajectory.Trajectory`: only ``completed`` is a
success; ``inaccurate`` is a run to the horizon in which some gains were solved inaccurately
(cvxpy ``optimal_inaccurate``)."""


def _velocities(
    x: FloatArray, alpha: FloatArray, delay: FloatArray, hist: SignalHistory, t: float, tol: float
) -> tuple[FloatArray, FloatArray, dict[str, Any]]:
    """Velocities at time t (one coordinate) and the data for the next-event search."""
    n = x.size
    recv, send = np.nonzero(alpha > 0)
    gains = alpha[recv, send]
    tau = delay[recv, send]
    delayed = tau > 0
    y = x[send].copy()
    slope = np.zeros(recv.size)
    nxt = np.full(recv.size, np.inf)
    if delayed.any():
        vals, slp, nb = hist.signal(send[delayed], t - tau[delayed])
        y[delayed], slope[delayed], nxt[delayed] = vals, slp, nb + tau[delayed]
    gap = y - x[recv]
    touching = np.abs(gap) <= tol
    external = np.zeros(n)
    np.add.at(external, recv[~touching], gains[~touching] * np.sign(gap[~touching]))
    v = external.copy()
    if touching.any():
        _solve_contacts(
            v,
            external,
            recv[touching],
            send[touching],
            gains[touching],
            delayed[touching],
            slope[touching],
            alpha,
            n,
        )
    return (
        v,
        slope,
        {
            "recv": recv,
            "send": send,
            "gap": gap,
            "delayed": delayed,
            "touching": touching,
            "next_break": nxt,
        },
    )


def _solve_contacts(
    v: FloatArray,
    external: FloatArray,
    recv: NDArray[np.intp],
    send: NDArray[np.intp],
    gains: FloatArray,
    delayed: NDArray[np.bool_],
    slope: FloatArray,
    alpha: FloatArray,
    n: int,
) -> None:
    """Fill ``v`` for the agents in contact, group by group (undelayed contacts couple).

    An undelayed contact of a with b means ``x_a = x_b``, so b's link to a (if any) is in
    contact too: the pair is one surface with gains ``alpha[a, b]`` and ``alpha[b, a]``.
    """
    und = ~delayed
    graph = sp.csr_array((np.ones(int(und.sum())), (recv[und], send[und])), shape=(n, n))
    _, group = connected_components(graph, directed=True, connection="weak")
    involved = np.unique(np.concatenate([recv, send[und]]))
    pairs = {
        (min(int(a), int(b)), max(int(a), int(b)))
        for a, b in zip(recv[und], send[und], strict=True)
    }
    for g in np.unique(group[involved]):
        members = involved[group[involved] == g]
        local = {int(a): i for i, a in enumerate(members)}
        contacts = [
            Contact(local[a], local[b], float(alpha[a, b]), float(alpha[b, a]))
            for a, b in sorted(pairs)
            if a in local
        ]
        contacts += [
            Contact(local[int(r)], -1, float(a), slope=float(q))
            for r, a, d, q in zip(recv, gains, delayed, slope, strict=True)
            if d and int(r) in local
        ]
        v[members] = contact_velocities(external[members], contacts)


def _next_event(
    t: float,
    t_end: float,
    v: FloatArray,
    slope: FloatArray,
    data: dict[str, Any],
    speed_bound: float,
) -> float:
    """The next event: a crossing, a delayed breakpoint that matters, or the interval's end.

    A delayed signal is linear only up to its next breakpoint.  A crossing predicted before it
    is exact.  Otherwise the link is looked at again at the breakpoint - but not before the gap
    could possibly close (``|gap| / (|v_l| + speed_bound)``), which skips the breakpoints of
    signals far from the agent listening to them.  A sliding contact always re-evaluates at the
    breakpoint, where the slope it follows changes.
    """
    recv, send, gap = data["recv"], data["send"], data["gap"]
    delayed, touching = data["delayed"], data["touching"]
    rate = np.where(delayed, slope, v[send]) - v[recv]
    closing = ~touching & (gap * rate < 0)
    cross = np.where(closing, t - gap / np.where(closing, rate, 1.0), np.inf)
    nb = np.where(
        delayed & (data["next_break"] > t + 1e-12 * (1.0 + abs(t))), data["next_break"], np.inf
    )
    earliest = t + np.abs(gap) / (np.abs(v[recv]) + speed_bound + 1e-300)
    revisit = np.where(touching, nb, np.where(cross <= nb, np.inf, np.maximum(nb, earliest)))
    candidate = np.minimum(np.where(cross <= nb, cross, np.inf), revisit)
    return float(min(candidate.min(initial=np.inf), t_end))


def _advance_coordinate(
    hist: SignalHistory,
    x: FloatArray,
    alpha: FloatArray,
    delay: FloatArray,
    t: float,
    t_end: float,
    budget: int,
) -> tuple[FloatArray, int]:
    """Event-driven integration of one coordinate over [t, t_end); returns x(t_end), events."""
    events = 0
    own_speed = float(alpha.sum(axis=1).max(initial=0.0))
    while t < t_end and events < budget:
        tol = 1e-12 * (1.0 + float(np.abs(x).max()))
        v, slope, data = _velocities(x, alpha, delay, hist, t, tol)
        hist.set_velocity(t, v)  # a velocity change now is a kink the listeners meet later
        delayed = data["delayed"]
        if delayed.any():
            lag = delay[data["recv"][delayed], data["send"][delayed]]
            data["next_break"][delayed] = hist.next_kink(data["send"][delayed], t - lag) + lag
        t_next = _next_event(t, t_end, v, slope, data, max(own_speed, hist.max_speed))
        if t_end - t_next <= 1e-13 * max(1.0, abs(t_end)):
            t_next = t_end
        x = x + v * (t_next - t)
        t = t_next
        hist.append(t, x)
        events += 1
    return x, events


def _seen(histories: list[SignalHistory], x: FloatArray, delay: FloatArray, t: float) -> FloatArray:
    """``seen[l, j, d] = x_j^d(t - tau_lj)`` from the histories."""
    n, dims = x.shape
    out = np.broadcast_to(x[None, :, :], (n, n, dims)).copy()
    rows, cols = np.nonzero(delay > 0)
    for d, hist in enumerate(histories):
        if rows.size:
            out[rows, cols, d] = hist.signal(cols, t - delay[rows, cols])[0]
    return out


def _check_inputs(sequence: SwitchingSequence, x0: ArrayLike, horizon: float) -> FloatArray:
    x = np.asarray(x0, dtype=np.float64)
    x = x[:, None] if x.ndim == 1 else x
    if x.ndim != 2 or x.shape[0] != sequence.n_agents:
        raise DimensionError(
            f"x0: expected shape ({sequence.n_agents},) or "
            f"({sequence.n_agents}, n), got {np.shape(x0)}"
        )
    if not np.all(np.isfinite(x)):
        raise DimensionError("x0: initial states must be finite")
    if not np.isfinite(horizon) or horizon <= sequence.t0:
        raise DimensionError(
            f"horizon: expected a finite time > t0 = {sequence.t0:g}, got {horizon}"
        )
    return x


def simulate_event_driven(
    sequence: SwitchingSequence,
    x0: ArrayLike,
    gain_rule: GainRule | Any,
    *,
    horizon: float,
    max_events: int | None = None,
    progress: Callable[[float], None] | None = None,
) -> Trajectory:
    """Exact event-driven simulation of the closed loop on ``[t0, horizon]``.

    Parameters
    ----------
    sequence : SwitchingSequence
        Matrices, dwell times and delays.
    x0 : (N,) or (N, n) array_like
        Initial states (and constant history before t0).
    gain_rule : GainSynthesizer or callable ``(k, t_k, x(t_k), seen) -> GainResult``
        Chooses the gains at each switching instant.
    horizon : float
        End time.
    max_events : int, optional
        Stop with status ``event_limit`` after this many events (guards Zeno behaviour and
        bounds the run's memory); default the ``events`` limit in force (:mod:`optcoord.limits`,
        1,000,000).
    progress : callable, optional
        Called with the current time after each switching interval.
    """
    return _closed_loop(
        sequence,
        x0,
        gain_rule,
        horizon,
        progress,
        lambda hists, x, alpha, t, t_end, left: _interval_event(
            hists, x, alpha, sequence.delay, t, t_end, left
        ),
        limits.current().events if max_events is None else max_events,
        "event",
    )


def _interval_event(
    hists: list[SignalHistory],
    x: FloatArray,
    alpha: FloatArray,
    delay: FloatArray,
    t: float,
    t_end: float,
    left: int,
) -> tuple[FloatArray, int]:
    out = np.empty_like(x)
    total = 0
    for d, hist in enumerate(hists):
        out[:, d], events = _advance_coordinate(hist, x[:, d], alpha, delay, t, t_end, left)
        total += events
    return out, total


def simulate_fixed_step(
    sequence: SwitchingSequence,
    x0: ArrayLike,
    gain_rule: GainRule | Any,
    *,
    horizon: float,
    step: float,
    progress: Callable[[float], None] | None = None,
) -> Trajectory:
    """Explicit Euler with ``sgn(0) = 0`` and step ``step`` (aligned to switching instants)."""
    if not np.isfinite(step) or step <= 0:
        raise DimensionError(f"step: expected a number > 0, got {step}")
    delay = sequence.delay

    def interval(
        hists: list[SignalHistory],
        x: FloatArray,
        alpha: FloatArray,
        t: float,
        t_end: float,
        left: int,
    ) -> tuple[FloatArray, int]:
        steps = max(1, int(np.ceil((t_end - t) / step - 1e-9)))
        grid = np.linspace(t, t_end, steps + 1)
        recv, send = np.nonzero(alpha > 0)
        gains, tau = alpha[recv, send], delay[recv, send]
        for a, b in itertools.pairwise(grid):
            new = np.empty_like(x)
            for d, hist in enumerate(hists):
                y = np.where(tau > 0, hist.signal(send, a - tau)[0], x[send, d])
                u = np.zeros(x.shape[0])
                np.add.at(u, recv, gains * np.sign(y - x[recv, d]))
                new[:, d] = x[:, d] + (b - a) * u
            x = new
            for d, hist in enumerate(hists):
                hist.append(float(b), x[:, d])
        return x, steps

    return _closed_loop(sequence, x0, gain_rule, horizon, progress, interval, 10**12, "fixed_step")


def _closed_loop(
    sequence: SwitchingSequence,
    x0: ArrayLike,
    gain_rule: Any,
    horizon: float,
    progress: Callable[[float], None] | None,
    interval: Any,
    max_events: int,
    method: str,
) -> Trajectory:
    x = _check_inputs(sequence, x0, horizon)
    rule = gain_rule.synthesize if hasattr(gain_rule, "synthesize") else gain_rule
    n, dims = x.shape
    hists = [SignalHistory(sequence.t0, x[:, d].copy()) for d in range(dims)]
    times = sequence.switching_times(horizon)
    ends = np.append(times[1:], horizon)
    alphas, results, index = [], [], []
    status, message, events = COMPLETED, "", 0
    for k, (t_k, t_end) in enumerate(zip(times, ends, strict=True)):
        result = rule(k, float(t_k), x.copy(), _seen(hists, x, sequence.delay, float(t_k)))
        results.append(result)
        if not result.success and result.status in ("infeasible", "solver_error"):
            status, message = GAIN_FAILED, result.message
            break
        alphas.append(np.asarray(result.alpha, dtype=np.float64))
        index.append(sequence.index_at_instant(k))
        x, used = interval(hists, x, alphas[-1], float(t_k), float(t_end), max_events - events)
        events += used
        if events >= max_events:
            status, message = (
                EVENT_LIMIT,
                f"stopped after {events} events at t = {hists[0].t[-1]:g}",
            )
            break
        if progress is not None:
            progress(float(t_end))
    t_all, x_all = _merge(hists)
    if status == COMPLETED:
        unit = {"event": "events", "fixed_step": "steps"}.get(method, "intervals")
        message = f"simulated to t = {horizon:g} s ({events} {unit})"
        status, message = _accuracy(results, message)
    return Trajectory(
        t=t_all,
        x=x_all,
        switch_times=np.asarray(times[: len(alphas)]),
        alpha=np.asarray(alphas).reshape(len(alphas), n, n),
        matrix_index=np.asarray(index, dtype=np.intp),
        gain_results=tuple(results),
        status=status,
        success=status == COMPLETED,
        message=message,
        events=events,
        horizon=float(horizon),
        method=method,
    )


def _accuracy(results: list[GainResult], message: str) -> tuple[str, str]:
    """``inaccurate`` (with the instants) when any gains were solved inaccurately."""
    rough = [r for r in results if r.status == INACCURATE]
    if not rough:
        return COMPLETED, message
    return INACCURATE, (
        f"{message}, but the gains of {len(rough)} instant(s) were solved inaccurately "
        f"(first: {rough[0].message}; instants {[r.instant for r in rough[:10]]})"
    )


def _merge(hists: list[SignalHistory]) -> tuple[FloatArray, FloatArray]:
    times = np.unique(np.concatenate([h.t for h in hists]))
    x = np.stack([interpolate(h.t, h.x, times) for h in hists], axis=-1)
    return times, np.asarray(x, dtype=np.float64)


def simulate_linear_consensus(
    sequence: SwitchingSequence,
    x0: ArrayLike,
    gain_rule: Any,
    *,
    horizon: float,
    samples_per_interval: int = 20,
) -> Trajectory:
    """The linear cooperative control (10), ``u_l = sum_j alpha_lj (x_j - x_l)``, for comparison.

    Exact: on each interval ``x' = -L_alpha x`` with ``L_alpha = diag(alpha 1) - alpha``, so
    ``x(t) = expm(-L_alpha (t - t_k)) x(t_k)`` (scipy.linalg.expm), sampled
    ``samples_per_interval`` times per interval.  Delays are not supported (a delay-differential
    equation); a sequence with delays is an error.
    """
    from scipy.linalg import expm

    if sequence.delay_bound > 0:
        raise DimensionError("simulate_linear_consensus: delays are not supported")

    def interval(
        hists: list[SignalHistory],
        x: FloatArray,
        alpha: FloatArray,
        t: float,
        t_end: float,
        left: int,
    ) -> tuple[FloatArray, int]:
        lap = np.diag(alpha.sum(axis=1)) - alpha
        for g in np.linspace(t, t_end, samples_per_interval + 1)[1:]:
            state = expm(-lap * (g - t)) @ x
            for d, hist in enumerate(hists):
                hist.append(float(g), state[:, d])
        return expm(-lap * (t_end - t)) @ x, 1

    return _closed_loop(sequence, x0, gain_rule, horizon, None, interval, 10**12, "linear")
