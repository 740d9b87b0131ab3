"""Is a sign-consensus run what it claims to be?  (report (12), (16); docs/run-directory.md)

A run directory holds sampled states ``x`` (T, N, n) at times ``t``, the switching instants
``t_k`` and the gains ``alpha[k]`` held on ``[t_k, t_{k+1})``.  The gain and Lyapunov checks
read those numbers; this checker decides whether they can be trusted at all, from the
problem's own schedule and initial states:

1. **schedule**: the instants are the problem's ``t_k`` up to the end of the run;
2. **initial**: ``x(t_0)`` is the problem's initial state;
3. **coverage**: the samples start at ``t_0``, reach past the last instant, and are
   continuous (a repeated time carries one state);
4. **solution**: ``x`` solves the closed loop under the recorded gains.  Between samples ``x``
   is linear, so each segment has one velocity per agent and coordinate; at the segment's
   midpoint agent l's velocity must lie in the Filippov set of the sign law taken term by term,
   ``sum_j alpha_lj sgn(d_lj)`` with ``sgn(0)`` anywhere in [-1, 1], where
   ``d_lj = x_j(t - tau_lj) - x_l(t)`` (the signal before ``t_0`` is ``x(t_0)``).  A ``d_lj``
   within ``contact_atol = contact_rtol (1 + max |x|)`` of 0 counts as a contact.

Tolerances are stated, and relative to the law's own scale, so that the check means the same
at every magnitude of the gains.  States agree (points 2-3) when within ``state_rtol (1 +
max |x|)``.  On a segment ``[t_i, t_i + h]`` agent l's velocity may differ from its sign law by

``velocity_rtol * sum_j alpha_lj  +  8 eps ((max |x| + |v| max |t|) / h + |v|)``

(the maxima over the segment's two samples): the first term is relative to the agent's own
gains (the sign law is homogeneous of degree one in them, so a gain changed by more than
``velocity_rtol`` of the agent's total is refused whatever the gains' magnitude); the second is
the rounding of the samples themselves - a velocity read back as ``(x_{i+1} - x_i) / h`` from
floating-point samples carries an error of about ``eps |x| / h`` from the states' last bits,
``eps |v| |t| / h`` from the times' (a state interpolated at a time known to ``eps |t|`` is off
by ``|v|`` times that), and ``eps |v|`` from the division, with a factor 8 for the
interpolation of merged coordinates and the simulator's own update.  On a segment of 1e-11 s
at t = 0.74 the second term is about 3e-5 of the velocity: such a segment says little, and is
not refused for it.  The checker is written from the definitions above and shares no code with
optcoord's simulator.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from verify.inputs import InvalidInput, delay_on_links, instant_matrices
from verify.trajectories import interpolate, interpolate_agents
from verify.verdict import Verdict

__all__ = ["CONDITION", "check_run_consistency"]

CONDITION = "the run is a solution of the closed loop"

FloatArray = NDArray[np.float64]


def check_run_consistency(
    t: ArrayLike,
    x: ArrayLike,
    switch_times: ArrayLike,
    alpha: Any,
    *,
    schedule: ArrayLike,
    initial: ArrayLike,
    delay: ArrayLike = 0.0,
    state_rtol: float = 1e-9,
    velocity_rtol: float = 1e-9,
    contact_rtol: float = 1e-11,
) -> Verdict:
    """Check the four points of the module docstring, in order; the first failure is named.

    Parameters
    ----------
    t : (T,) array_like
        Sample times.
    x : (T, N) or (T, N, n) array_like
        States at ``t``.
    switch_times : (K,) array_like
        The instants the run used.
    alpha : (K, N, N) array_like, or sequence of K (N, N) matrices (scipy.sparse allowed)
        ``alpha[k, l, j]``, the gains on ``[t_k, t_{k+1})``; checked link by link, in blocks
        of segments, so a large sparse network needs no N x N array.
    schedule : (K',) array_like
        The problem's switching instants up to the end of the run (e.g.
        ``SwitchingSequence.switching_times(t[-1])``).
    initial : (N,) or (N, n) array_like
        The problem's initial states.
    delay : float or (N, N) array_like
        ``tau_lj`` (0: Theorem 1).
    state_rtol : float
        States agree within ``state_rtol (1 + max |x|)`` (the initial state, continuity).
    velocity_rtol : float
        A velocity may leave its sign law's set by this fraction of the agent's total gain
        ``sum_j alpha_lj`` (plus the rounding of the samples, module docstring).
    contact_rtol : float
        ``|d_lj| <= contact_rtol (1 + max |x|)`` is a contact (its term anywhere in
        ``[-alpha_lj, alpha_lj]``); above it the term is ``alpha_lj sgn(d_lj)``.

    Examples
    --------
    >>> t = [0.0, 0.5, 1.0]                  # agent 1 follows agent 0 at unit gain, then slides
    >>> x = [[[0.0], [-0.5]], [[0.0], [0.0]], [[0.0], [0.0]]]
    >>> alpha = [[[0, 0], [1, 0]]]
    >>> check_run_consistency(t, x, [0.0], alpha, schedule=[0.0], initial=[[0], [-0.5]]).holds
    True
    """
    ts = _array(t, "t")
    xs = _array(x, "x")
    xs = xs[:, :, None] if xs.ndim == 2 else xs
    tk = _array(switch_times, "switch_times")
    expected = _array(schedule, "schedule")
    x0 = _array(initial, "initial").reshape(xs.shape[1], -1) if xs.ndim == 3 else None
    if ts.ndim != 1 or xs.ndim != 3 or xs.shape[0] != ts.size or ts.size == 0:
        raise InvalidInput(f"t, x: expected (T,) and (T, N, n), got {ts.shape} and {xs.shape}")
    n_agents = xs.shape[1]
    gains = instant_matrices(alpha, tk.size, n_agents, "alpha")
    tau = _array(delay, "delay")
    if tau.ndim != 0 and tau.shape != (n_agents, n_agents):
        raise InvalidInput(
            f"delay: expected one number or ({n_agents}, {n_agents}), got shape {tau.shape}"
        )
    scale = 1.0 + float(np.abs(xs).max())
    atol = state_rtol * scale
    time_tol = 1e-9 * (1.0 + float(np.abs(ts).max()))
    failure = (
        _schedule(tk, expected, time_tol)
        or _initial(xs[0], x0, atol)
        or _coverage(ts, xs, tk, atol, time_tol)
        or _solution(ts, xs, tk, gains, tau, contact_rtol * scale, velocity_rtol)
    )
    if failure is not None:
        part, where, message = failure
        return Verdict(
            CONDITION,
            False,
            None,
            state_rtol,
            None,
            {"first_failure": part, **where},
            f"{part}: {message}",
            no_margin="a structural check: the run either is a solution or is not",
        )
    segments = int(np.count_nonzero(np.diff(ts) > 0))
    return Verdict(
        CONDITION,
        True,
        0.0,
        state_rtol,
        {"instants": int(tk.size), "segments": segments, "samples": int(ts.size)},
        None,
        f"the {tk.size} instants are the problem's, x(t0) is its initial state, and all "
        f"{segments} segments follow the sign law under the recorded gains",
    )


def _array(value: Any, name: str) -> FloatArray:
    arr = np.asarray(value)
    if np.iscomplexobj(arr) or not np.issubdtype(arr.dtype, np.number):
        raise InvalidInput(f"{name}: expected real numbers, got dtype {arr.dtype}")
    arr = arr.astype(np.float64)
    if not np.isfinite(arr).all():
        raise InvalidInput(f"{name}: expected finite numbers")
    return arr


Failure = tuple[str, dict[str, Any], str] | None


def _schedule(tk: FloatArray, expected: FloatArray, tol: float) -> Failure:
    if tk.size != expected.size:
        return (
            "schedule",
            {"instants": int(tk.size), "expected_instants": int(expected.size)},
            f"the run has {tk.size} switching instants where the problem's schedule has "
            f"{expected.size} up to the end of the run",
        )
    off = np.flatnonzero(np.abs(tk - expected) > tol)
    if off.size:
        k = int(off[0])
        return (
            "schedule",
            {"first_instant": k, "time": float(tk[k]), "expected_time": float(expected[k])},
            f"instant {k} is at t = {tk[k]:.12g}, the problem's t_{k} is {expected[k]:.12g}",
        )
    return None


def _initial(first: FloatArray, x0: FloatArray | None, atol: float) -> Failure:
    if x0 is None or x0.shape != first.shape:
        return ("initial", {}, f"expected initial states of shape {first.shape}")
    off = np.argwhere(np.abs(first - x0) > atol)
    if off.size:
        l, c = (int(v) for v in off[0])
        return (
            "initial",
            {"first_agent": l, "coordinate": c, "value": float(first[l, c])},
            f"x_{l}(t0) = {first[l, c]:.12g} is not the problem's initial state {x0[l, c]:.12g}",
        )
    return None


def _coverage(ts: FloatArray, xs: FloatArray, tk: FloatArray, atol: float, tol: float) -> Failure:
    if ts.size < 2 or np.any(np.diff(ts) < 0):
        return ("coverage", {}, f"expected at least two non-decreasing sample times, got {ts.size}")
    if tk.size and (abs(ts[0] - tk[0]) > tol or ts[-1] <= tk[-1]):
        return (
            "coverage",
            {"first_time": float(ts[0]), "last_time": float(ts[-1])},
            f"the samples span [{ts[0]:g}, {ts[-1]:g}] but the instants [{tk[0]:g}, {tk[-1]:g}]",
        )
    repeat = np.flatnonzero(np.diff(ts) == 0)
    jump = [i for i in repeat if np.abs(xs[i + 1] - xs[i]).max() > atol]
    if jump:
        i = int(jump[0])
        return (
            "coverage",
            {"first_sample": i, "time": float(ts[i])},
            f"the state jumps at t = {ts[i]:g} (samples {i} and {i + 1}): a solution is continuous",
        )
    return None


def _solution(
    ts: FloatArray,
    xs: FloatArray,
    tk: FloatArray,
    gains: list[sp.csr_array],
    tau: FloatArray,
    atol: float,
    velocity_rtol: float,
) -> Failure:
    seg = np.flatnonzero(np.diff(ts) > 0)
    mid = 0.5 * (ts[seg] + ts[seg + 1])
    k = np.searchsorted(tk, mid, side="right") - 1
    if tk.size == 0 or np.any(k < 0):
        return ("solution", {}, "samples before the first switching instant have no gains")
    n, dims = xs.shape[1], xs.shape[2]
    instants, which = np.unique(k, return_inverse=True)  # which: each segment's instant
    links = _Links(gains, instants, tau, n)
    per_segment = links.count[which] * dims + n * dims  # the values a segment's check holds
    first: tuple[int, int, int, float, float, float] | None = None
    violating = 0
    filled = np.cumsum(per_segment)
    bounds = np.searchsorted(filled, np.arange(_CHUNK, filled[-1] if filled.size else 0, _CHUNK))
    for part in np.split(np.arange(seg.size), np.unique(bounds)):
        if not part.size:
            continue
        found, count = _segments(ts, xs, seg[part], mid[part], which[part], links, atol,
                                 velocity_rtol)  # fmt: skip
        violating += count
        if first is None and found is not None:
            first = (int(part[found[0]]), *found[1:])
    if first is None:
        return None
    s, l, c, velocity, low, high = first
    where = {
        "first_time": float(mid[s]),
        "first_agent": l,
        "coordinate": c,
        "instant": int(k[s]),
        "velocity": velocity,
        "allowed": [low, high],
        "segments_violating": violating,
    }
    return (
        "solution",
        where,
        f"on [{ts[seg[s]]:.6g}, {ts[seg[s] + 1]:.6g}] agent {l} moves at {velocity:.6g}, but its "
        f"sign law under the gains of instant {int(k[s])} allows [{low:.6g}, {high:.6g}]",
    )


class _Links:
    """The links (l listens to j, l != j) of the instants the segments fall in, end to end:
    instant i's are ``rows[start[i]:start[i] + count[i]]`` (and ``cols``, ``gain``, ``lag``);
    ``total[i]`` is each agent's total gain at that instant."""

    def __init__(
        self, gains: list[sp.csr_array], instants: NDArray[np.intp], tau: FloatArray, n: int
    ) -> None:
        parts = []
        for instant in instants:
            coo = gains[int(instant)].tocoo()
            off = coo.row != coo.col
            parts.append((coo.row[off].astype(np.intp), coo.col[off].astype(np.intp),
                          coo.data[off].astype(np.float64)))  # fmt: skip
        self.count = np.array([p[0].size for p in parts], dtype=np.intp)
        self.start = np.concatenate([[0], np.cumsum(self.count)[:-1]]).astype(np.intp)
        self.rows, self.cols, self.gain = (np.concatenate([p[i] for p in parts]) for i in range(3))
        self.lag = delay_on_links(tau, self.rows, self.cols, n)
        owner = np.repeat(np.arange(instants.size), self.count)
        self.total = np.bincount(
            owner * n + self.rows, weights=self.gain, minlength=instants.size * n
        ).reshape(instants.size, n)


_EPS = float(np.finfo(np.float64).eps)

_CHUNK = 4_000_000
"""Segments are checked in blocks of about this many (segment, link) values."""


def _segments(
    ts: FloatArray,
    xs: FloatArray,
    seg: NDArray[np.intp],
    mid: FloatArray,
    which: NDArray[np.intp],
    links: _Links,
    atol: float,
    velocity_rtol: float,
) -> tuple[tuple[int, int, int, float, float, float] | None, int]:
    """Point 4 on some segments (``which``: each one's instant among ``links``): the first
    violation (its position in ``seg``, agent, coordinate, velocity, allowed interval) and the
    number of violating segments.  Every (segment, link) pair at once: the sums of the sign
    law are bincounts over (segment, agent)."""
    n = xs.shape[1]
    size, dims = seg.size, xs.shape[2]
    h = ts[seg + 1] - ts[seg]
    velocity = (xs[seg + 1] - xs[seg]) / h[:, None, None]  # (S, N, n)
    own = interpolate(ts, xs, mid)  # (S, N, n)
    count = links.count[which]
    pair_seg = np.repeat(np.arange(size), count)
    begin = np.cumsum(count) - count
    link = np.arange(pair_seg.size) - np.repeat(begin - links.start[which], count)
    rows, cols, gain = links.rows[link], links.cols[link], links.gain[link]
    # seen = x_j(mid - tau_lj) for each segment's link (l, j), constant before t_0
    when = np.maximum(mid[pair_seg] - links.lag[link], ts[0])
    d = interpolate_agents(ts, xs, when, cols) - own[pair_seg, rows]  # (P, n)
    contact = np.abs(d) <= atol
    sgn = np.where(contact, 0.0, np.sign(d))
    slot = pair_seg * n + rows

    def per_agent(values: NDArray[Any]) -> FloatArray:  # (P, n) -> (S, N, n), gain-weighted
        out = [np.bincount(slot, weights=gain * values[:, c], minlength=size * n)
               for c in range(dims)]  # fmt: skip
        return np.asarray(np.stack(out, axis=-1), dtype=np.float64).reshape(size, n, dims)

    centre = per_agent(sgn)
    slack = per_agent(contact.astype(np.float64))
    total = links.total[which]  # (S, N)
    last = np.maximum(np.abs(ts[seg]), np.abs(ts[seg + 1]))[:, None, None]
    scale = np.maximum(np.abs(xs[seg]), np.abs(xs[seg + 1])) + np.abs(velocity) * last
    rounding = 8.0 * _EPS * (scale / h[:, None, None] + np.abs(velocity))
    allowed = rounding + velocity_rtol * total[:, :, None]
    excess = np.abs(velocity - centre) - slack - allowed
    bad = np.argwhere(excess > 0)
    if not bad.size:
        return None, 0
    s, l, c = (int(v) for v in bad[0])
    return (
        (
            s,
            l,
            c,
            float(velocity[s, l, c]),
            float(centre[s, l, c] - slack[s, l, c]),
            float(centre[s, l, c] + slack[s, l, c]),
        ),
        int(np.unique(bad[:, 0]).size),
    )
