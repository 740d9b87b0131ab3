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
   within the state tolerance of 0 counts as a contact.

Tolerances are stated: states agree when within ``atol_state = state_rtol (1 + max |x|)``;
a segment of length h allows a velocity error of ``2 atol_state / h + velocity_rtol (1 +
sum_j alpha_lj)``.  The checker is written from the definitions above and shares no code with
optcoord's simulator.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from verify.inputs import InvalidInput
from verify.trajectories import interpolate
from verify.verdict import Verdict

__all__ = ["CONDITION", "check_run_consistency"]

CONDITION = "the run is a solution of the closed loop"

FloatArray = NDArray[np.float64]


def check_run_consistency(
    t: ArrayLike,
    x: ArrayLike,
    switch_times: ArrayLike,
    alpha: ArrayLike,
    *,
    schedule: ArrayLike,
    initial: ArrayLike,
    delay: ArrayLike = 0.0,
    state_rtol: float = 1e-9,
    velocity_rtol: float = 1e-7,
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
    alpha : (K, N, N) array_like
        ``alpha[k, l, j]``, the gains on ``[t_k, t_{k+1})``.
    schedule : (K',) array_like
        The problem's switching instants up to the end of the run (e.g.
        ``SwitchingSequence.switching_times(t[-1])``).
    initial : (N,) or (N, n) array_like
        The problem's initial states.
    delay : float or (N, N) array_like
        ``tau_lj`` (0: Theorem 1).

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
    tk, gains = _array(switch_times, "switch_times"), _array(alpha, "alpha")
    expected = _array(schedule, "schedule")
    x0 = _array(initial, "initial").reshape(xs.shape[1], -1) if xs.ndim == 3 else None
    if ts.ndim != 1 or xs.ndim != 3 or xs.shape[0] != ts.size or ts.size == 0:
        raise InvalidInput(f"t, x: expected (T,) and (T, N, n), got {ts.shape} and {xs.shape}")
    n_agents = xs.shape[1]
    if gains.shape != (tk.size, n_agents, n_agents):
        raise InvalidInput(
            f"alpha: expected ({tk.size}, {n_agents}, {n_agents}), got {gains.shape}"
        )
    tau = np.broadcast_to(_array(delay, "delay"), (n_agents, n_agents))
    scale = 1.0 + float(np.abs(xs).max())
    atol = state_rtol * scale
    time_tol = 1e-9 * (1.0 + float(np.abs(ts).max()))
    failure = (
        _schedule(tk, expected, time_tol)
        or _initial(xs[0], x0, atol)
        or _coverage(ts, xs, tk, atol, time_tol)
        or _solution(ts, xs, tk, gains, tau, atol, velocity_rtol)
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
    gains: FloatArray,
    tau: FloatArray,
    atol: float,
    velocity_rtol: float,
) -> Failure:
    seg = np.flatnonzero(np.diff(ts) > 0)
    h = ts[seg + 1] - ts[seg]
    mid = 0.5 * (ts[seg] + ts[seg + 1])
    velocity = (xs[seg + 1] - xs[seg]) / h[:, None, None]  # (S, N, n)
    k = np.searchsorted(tk, mid, side="right") - 1
    if tk.size == 0 or np.any(k < 0):
        return ("solution", {}, "samples before the first switching instant have no gains")
    a = gains[k]  # (S, N, N)
    own = interpolate(ts, xs, mid)  # (S, N, n)
    n = xs.shape[1]
    # seen[s, l, j] = x_j(mid_s - tau_lj), constant before t_0: one interpolation per sender
    seen = np.empty((mid.size, n, n, xs.shape[2]))
    for j in range(n):
        when = np.maximum(mid[:, None] - tau[None, :, j], ts[0])  # (S, l)
        seen[:, :, j] = interpolate(ts, xs[:, j], when)
    d = seen - own[:, :, None, :]
    contact = np.abs(d) <= atol
    sgn = np.where(contact, 0.0, np.sign(d))
    off_diag = a * (1.0 - np.eye(n))[None]
    centre = np.einsum("slj,sljc->slc", off_diag, sgn)
    slack = np.einsum("slj,sljc->slc", off_diag, contact.astype(float))
    allowed = 2 * atol / h[:, None, None] + velocity_rtol * (1 + off_diag.sum(axis=2))[:, :, None]
    excess = np.abs(velocity - centre) - slack - allowed
    bad = np.argwhere(excess > 0)
    if bad.size:
        s, l, c = (int(v) for v in bad[0])
        return (
            "solution",
            {
                "first_time": float(mid[s]),
                "first_agent": l,
                "coordinate": c,
                "instant": int(k[s]),
                "velocity": float(velocity[s, l, c]),
                "allowed": [
                    float(centre[s, l, c] - slack[s, l, c]),
                    float(centre[s, l, c] + slack[s, l, c]),
                ],
                "segments_violating": int(np.unique(bad[:, 0]).size),
            },
            f"on [{ts[seg[s]]:.6g}, {ts[seg[s] + 1]:.6g}] agent {l} moves at "
            f"{velocity[s, l, c]:.6g}, but its sign law under the gains of instant {k[s]} allows "
            f"[{centre[s, l, c] - slack[s, l, c]:.6g}, {centre[s, l, c] + slack[s, l, c]:.6g}]",
        )
    return None
