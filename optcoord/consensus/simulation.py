"""Hybrid simulation of sign consensus with switching topologies and delays (report (12), (16)).

``x_l' = sum_j alpha_lj sgn(x_j(t - tau_lj) - x_l(t))``, with the gains ``alpha`` held on each
``[t_k, t_{k+1})`` and chosen at ``t_k`` by a gain rule (a
:class:`~optcoord.consensus.gains.GainSynthesizer` or any callable returning a
:class:`~optcoord.consensus.gain_result.GainResult`).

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

import functools
import itertools
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from optcoord import limits
from optcoord.consensus.contact_groups import group_velocities
from optcoord.consensus.crossing_events import LinkIndexes, advance_undelayed
from optcoord.consensus.gains import GainResult
from optcoord.consensus.held_gains import HeldGains, held_gains, held_links
from optcoord.consensus.trajectory import (
    COMPLETED,
    EVENT_LIMIT,
    GAIN_FAILED,
    INACCURATE,
    SIM_STATUSES,
    IntervalGains,
    SignalHistory,
    Trajectory,
    interpolate,
)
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


def _velocities(
    x: FloatArray,
    links: HeldGains,
    hist: SignalHistory,
    t: float,
    tol: float,
    cache: dict[tuple[bytes, ...], FloatArray] | None = None,
) -> tuple[FloatArray, FloatArray, dict[str, Any]]:
    """Velocities at time t (one coordinate) and the data for the next-event search."""
    n = x.size
    recv, send, gains, tau = links.recv, links.send, links.gain, links.tau
    delayed, any_delayed = links.delayed, links.any_delayed
    y = x[send]
    slope = np.zeros(recv.size)
    nxt = np.full(recv.size, np.inf)
    if any_delayed:
        vals, slp, nb = hist.signal(send[delayed], t - tau[delayed])
        y[delayed], slope[delayed], nxt[delayed] = vals, slp, nb + tau[delayed]
    gap = y - x[recv]
    touching = np.abs(gap) <= tol
    terms = gains * np.sign(gap)  # every term constant while its sign holds
    any_touching = bool(touching.any())
    if any_touching:
        terms[touching] = 0.0  # a contact's term is decided by the sliding convention
    external = np.bincount(recv, weights=terms, minlength=n).astype(np.float64)
    v = external.copy()
    if any_touching:
        group_velocities(
            v,
            external,
            recv[touching],
            send[touching],
            gains[touching],
            delayed[touching],
            slope[touching],
            links.undelayed_gain_of,
            cache,
        )
    return (
        v,
        slope,
        {
            "recv": recv,
            "send": send,
            "gap": gap,
            "delayed": delayed,
            "any_delayed": any_delayed,
            "touching": touching,
            "next_break": nxt,
        },
    )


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
    if not data["any_delayed"]:  # only crossings of undelayed neighbours: no breakpoints
        rate = v[send] - v[recv]
        closing = (gap * rate < 0) & ~touching
        if not closing.any():
            return t_end
        return float(min(t - (gap[closing] / rate[closing]).max(), t_end))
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
    links: HeldGains,
    t: float,
    t_end: float,
    budget: int,
) -> tuple[FloatArray, int]:
    """Event-driven integration of one coordinate over [t, t_end), every link evaluated at
    every event (the delayed signals' breakpoints are events too); returns x(t_end), events."""
    groups: dict[tuple[bytes, ...], FloatArray] = {}  # contact groups solved on this interval
    events = 0
    own_speed = links.own_speed
    while t < t_end and events < budget:
        tol = 1e-12 * (1.0 + float(np.abs(x).max()))
        v, slope, data = _velocities(x, links, hist, t, tol, groups)
        hist.set_velocity(t, v)  # a velocity change now is a kink the listeners meet later
        delayed = data["delayed"]
        if data["any_delayed"]:
            lag = links.tau[delayed]
            data["next_break"][delayed] = hist.next_kink(data["send"][delayed], t - lag) + lag
        t_next = _next_event(t, t_end, v, slope, data, max(own_speed, hist.max_speed))
        x, t = hist.step(x, v, t, t_next, t_end)
        events += 1
    return x, events


_BY_CROSSINGS = True
"""Integrate intervals without delays by per-link crossing times (tests switch it off to
compare with the evaluation of every link at every event)."""


def _seen(
    histories: list[SignalHistory], x: FloatArray, sequence: SwitchingSequence, t: float
) -> FloatArray:
    """``seen[l, j, d] = x_j^d(t - tau_lj)`` from the histories: the dense (N, N, n) input of a
    gain rule given as a plain callable."""
    n, dims = x.shape
    limits.require("dense_agents", n, "agents for a gain rule given as a callable (N x N seen)")
    out = np.broadcast_to(x[None, :, :], (n, n, dims)).copy()
    delay = sequence.delay
    rows, cols = np.nonzero(delay > 0)
    for d, hist in enumerate(histories):
        if rows.size:
            out[rows, cols, d] = hist.signal(cols, t - delay[rows, cols])[0]
    return out


def _seen_links(
    histories: list[SignalHistory],
    x: FloatArray,
    edges: NDArray[np.intp],
    tau: FloatArray,
    t: float,
) -> FloatArray:
    """What each receiver has of each sender on the links ``edges`` (E, 2) of S(t_k):
    ``x_j(t - tau_lj)``, (E, n) - the input of
    :meth:`~optcoord.consensus.gains.GainSynthesizer.synthesize_links`."""
    out = x[edges[:, 1]].copy()
    lagged = np.flatnonzero(tau > 0)
    for d, hist in enumerate(histories):
        if lagged.size:
            out[lagged, d] = hist.signal(edges[lagged, 1], t - tau[lagged])[0]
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

    Work and memory per event are O(N + links): the gains are held as links, and a
    :class:`~optcoord.consensus.gains.GainSynthesizer` is asked for the gains of the links of
    S(t_k) alone (:meth:`~optcoord.consensus.gains.GainSynthesizer.synthesize_links`), so a
    network given by ``edges`` is never N x N.  The trajectory stores one state per agent and
    event; the ``states`` limit bounds it.

    Parameters
    ----------
    sequence : SwitchingSequence
        Matrices, dwell times and delays.
    x0 : (N,) or (N, n) array_like
        Initial states (and constant history before t0).
    gain_rule : GainSynthesizer or callable ``(k, t_k, x(t_k), seen) -> GainResult``
        Chooses the gains at each switching instant.  A callable gets the dense
        ``seen[l, j] = x_j(t_k - tau_lj)`` (N, N, n), so it is refused above the
        ``dense_agents`` limit; its ``alpha`` may be dense or scipy.sparse.
    horizon : float
        End time.
    max_events : int, optional
        Stop with status ``event_limit`` after this many events (guards Zeno behaviour);
        default the ``events`` limit in force (:mod:`optcoord.limits`, 1,000,000).  The run
        also stops with ``event_limit`` before its samples would exceed the ``states`` limit.
    progress : callable, optional
        Called with the current time after each switching interval.
    """
    return _closed_loop(
        sequence,
        x0,
        gain_rule,
        horizon,
        progress,
        functools.partial(_interval_event, LinkIndexes()),
        limits.current().events if max_events is None else max_events,
        "event",
    )


def _interval_event(
    indexes: LinkIndexes,
    hists: list[SignalHistory],
    x: FloatArray,
    links: HeldGains,
    t: float,
    t_end: float,
    left: int,
) -> tuple[FloatArray, int]:
    """Each coordinate over [t, t_end): without delays by the per-link crossing times of
    :func:`~optcoord.consensus.crossing_events.advance_undelayed` (the links indexed once for
    all coordinates, by the run's ``indexes``), else by :func:`_advance_coordinate`."""
    out = np.empty_like(x)
    total = 0
    index = indexes.of(links) if _BY_CROSSINGS and not links.any_delayed else None
    for d, hist in enumerate(hists):
        if index is None:
            out[:, d], events = _advance_coordinate(hist, x[:, d], links, t, t_end, left - total)
        else:
            out[:, d], events = advance_undelayed(hist, x[:, d], index, t, t_end, left - total)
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

    def interval(
        hists: list[SignalHistory],
        x: FloatArray,
        links: HeldGains,
        t: float,
        t_end: float,
        left: int,
    ) -> tuple[FloatArray, int]:
        steps = max(1, int(np.ceil((t_end - t) / step - 1e-9)))
        grid = np.linspace(t, t_end, steps + 1)
        recv, send, gains, tau = links.recv, links.send, links.gain, links.tau
        for a, b in itertools.pairwise(grid):
            new = np.empty_like(x)
            for d, hist in enumerate(hists):
                y = (
                    np.where(tau > 0, hist.signal(send, a - tau)[0], x[send, d])
                    if links.any_delayed
                    else x[send, d]
                )
                u = np.bincount(recv, weights=gains * np.sign(y - x[recv, d]), minlength=x.shape[0])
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
    # Long on purpose: the loop over switching instants - gains, interval, limits, progress -
    # and the trajectory it builds.
    x = _check_inputs(sequence, x0, horizon)
    n, dims = x.shape
    by_links = hasattr(gain_rule, "synthesize_links")
    rule = gain_rule.synthesize if hasattr(gain_rule, "synthesize") else gain_rule
    late = sequence.delay_bound > 0
    hists = [SignalHistory(sequence.t0, x[:, d].copy(), delayed_readers=late) for d in range(dims)]
    times = sequence.switching_times(horizon)
    ends = np.append(times[1:], horizon)
    stored = max(1, limits.current().states // (n * dims))  # samples the `states` limit allows
    budget = min(max_events, stored)
    edges: dict[int, tuple[NDArray[np.intp], FloatArray]] = {}
    alphas: list[Any] = []  # CSR arrays, or results from links (built on access)
    results: list[GainResult] = []
    index: list[int] = []
    status, message, events = COMPLETED, "", 0
    for k, (t_k, t_end) in enumerate(zip(times, ends, strict=True)):
        matrix = sequence.index_at_instant(k)
        if by_links:
            if matrix not in edges:
                pairs = sequence.matrices[matrix].edges()
                edges[matrix] = (pairs, sequence.link_delays(pairs[:, 0], pairs[:, 1]))
            pairs, tau = edges[matrix]
            seen = _seen_links(hists, x, pairs, tau, float(t_k))
            result = gain_rule.synthesize_links(k, float(t_k), x.copy(), seen)
        else:
            result = rule(k, float(t_k), x.copy(), _seen(hists, x, sequence, float(t_k)))
        results.append(result)
        if not result.success and result.status in ("infeasible", "solver_error"):
            status, message = GAIN_FAILED, result.message
            break
        on_links = result.links() if isinstance(result, GainResult) else None
        links = (
            held_gains(result.alpha, sequence)
            if on_links is None
            else held_links(*on_links, sequence)
        )
        alphas.append(result if on_links is not None else sp.csr_array(result.alpha, dtype=float))
        index.append(matrix)
        x, used = interval(hists, x, links, float(t_k), float(t_end), budget - events)
        events += used
        if events >= budget:
            which = (
                f"the events limit ({max_events:,})"
                if budget == max_events
                else f"the states limit ({limits.current().states:,} stored values = "
                f"{stored:,} samples of {n} agents x {dims} coordinates; raise it with "
                "--limit states=VALUE)"
            )
            status = EVENT_LIMIT
            message = f"stopped after {events} events at t = {hists[0].t[-1]:g}: {which}"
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
        alpha=IntervalGains(alphas),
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
    if len(hists) == 1:  # views of the history's buffers: no copy of a large run
        return hists[0].t, hists[0].x[:, :, None]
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
    ``x(t) = expm(-L_alpha (t - t_k)) x(t_k)``, sampled ``samples_per_interval`` times per
    interval by :func:`scipy.sparse.linalg.expm_multiply` on the sparse Laplacian (no N x N
    matrix).  Delays are not supported (a delay-differential equation); a sequence with
    delays is an error.
    """
    from scipy.sparse.linalg import expm_multiply

    if sequence.delay_bound > 0:
        raise DimensionError("simulate_linear_consensus: delays are not supported")

    def interval(
        hists: list[SignalHistory],
        x: FloatArray,
        links: HeldGains,
        t: float,
        t_end: float,
        left: int,
    ) -> tuple[FloatArray, int]:
        n = x.shape[0]
        alpha = sp.csr_array((links.gain, (links.recv, links.send)), shape=(n, n))
        lap = sp.diags_array(np.asarray(alpha.sum(axis=1)).ravel()) - alpha
        states = expm_multiply(
            -sp.csc_array(lap), x, start=0.0, stop=t_end - t, num=samples_per_interval + 1
        )
        grid = np.linspace(t, t_end, samples_per_interval + 1)[1:]
        for g, state in zip(grid, states[1:], strict=True):
            for d, hist in enumerate(hists):
                hist.append(float(g), state[:, d])
        return np.asarray(states[-1], dtype=np.float64), 1

    return _closed_loop(sequence, x0, gain_rule, horizon, None, interval, 10**12, "linear")
