"""Lyapunov-type checks of sign consensus along a trajectory (discontinuous-control paper,
proof of Theorem 1, points (a) and (b)).

* (a) ``max_j x_j(t)`` never increases and ``min_j x_j(t)`` never decreases (per coordinate;
  with delays, the extremes over the window [t - r, t]);
* (b) contraction (18)-(19): over every window of consecutive switching intervals whose union
  of matrices is complete, the spread ``max_j x_j - min_j x_j`` shrinks by a factor < 1.

For vector states the spread is the largest over coordinates (the max-norm of (18)).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from verify.completeness import check_sequence
from verify.trajectories import interpolate
from verify.verdict import Verdict, no_rise

__all__ = [
    "adaptive_lyapunov_identity",
    "check_contraction",
    "check_extremes_monotone",
    "check_nonincreasing",
    "check_sign_consensus_lyapunov",
    "check_theorem4_conditions",
]


def _states(x: ArrayLike) -> NDArray[np.float64]:
    xs = np.asarray(x, dtype=np.float64)
    return xs[:, :, None] if xs.ndim == 2 else xs


def _window_extremes(
    ts: NDArray[np.float64], xs: NDArray[np.float64], r: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """max and min over agents and over the window [t_i - r, t_i], at each sample t_i.

    x is piecewise linear between samples, so the extremes over a window are at samples or at
    the window's left end (interpolated)."""
    hi, lo = xs.max(axis=1), xs.min(axis=1)  # (T, n)
    if r <= 0:
        return hi, lo
    out_hi, out_lo = hi.copy(), lo.copy()
    starts = np.searchsorted(ts, ts - r, side="left")
    for i, s in enumerate(starts):
        left = ts[i] - r
        seg = slice(s, i + 1)
        out_hi[i] = hi[seg].max(axis=0)
        out_lo[i] = lo[seg].min(axis=0)
        if s > 0 and left > ts[0]:  # the window's left end, between samples s - 1 and s
            w = (left - ts[s - 1]) / (ts[s] - ts[s - 1]) if ts[s] > ts[s - 1] else 0.0
            edge = xs[s - 1] + w * (xs[s] - xs[s - 1])
            out_hi[i] = np.maximum(out_hi[i], edge.max(axis=0))
            out_lo[i] = np.minimum(out_lo[i], edge.min(axis=0))
    return out_hi, out_lo


def check_extremes_monotone(
    t: ArrayLike, x: ArrayLike, *, delay_bound: float = 0.0, tolerance: float | None = None
) -> Verdict:
    """Point (a): the maximum never increases and the minimum never decreases.

    Without delays these are ``max_j x_j(t)`` and ``min_j x_j(t)``.  With delays (Theorem 2) an
    agent at the maximum may move towards an older, higher value of a neighbour, so the
    quantities that are monotone are the extremes over the delay window,
    ``max_{s in [t - r, t]} max_j x_j(s)`` (and the min likewise), r = ``delay_bound``: this is
    the reading of point (a) used for Theorem 2.

    ``tolerance`` defaults to ``1e-9 * (1 + max |x|)`` (rounding of a long run).  ``margin`` is
    minus the largest increase of a maximum or decrease of a minimum between samples.
    """
    ts, xs = np.asarray(t, dtype=np.float64), _states(x)
    tol = 1e-9 * (1.0 + float(np.abs(xs).max())) if tolerance is None else float(tolerance)
    hi, lo = _window_extremes(ts, xs, float(delay_bound))
    rise = np.diff(hi, axis=0)  # (T-1, n), should be <= 0
    fall = -np.diff(lo, axis=0)  # should be <= 0
    worst_step = np.maximum(rise, fall).max(axis=1) if rise.size else np.zeros(0)
    worst = float(worst_step.max(initial=-np.inf)) if worst_step.size else 0.0
    name = (
        "extremes monotone (proof point (a))"
        if delay_bound <= 0
        else f"extremes over the delay window r = {delay_bound:g} monotone (point (a))"
    )
    if worst > tol:
        i = int(np.argmax(worst_step > tol))
        return Verdict(
            condition=name,
            holds=False,
            margin=-worst,
            tolerance=tol,
            witness=None,
            counterexample={
                "first_time": float(ts[i + 1]),
                "first_step": i,
                "increase": float(worst_step[i]),
            },
            message=f"a maximum rose or a minimum fell by {worst_step[i]:.3g} at t = {ts[i + 1]:g}",
        )
    return Verdict(
        condition=name,
        holds=True,
        margin=-worst,
        tolerance=tol,
        witness={"samples": int(ts.size), "delay_bound": float(delay_bound)},
        counterexample=None,
        message=f"max never rose and min never fell over {ts.size} samples",
    )


def check_contraction(
    t: ArrayLike,
    x: ArrayLike,
    switch_times: ArrayLike,
    matrices: Any,
    *,
    delay_bound: float = 0.0,
    spread_floor: float | None = None,
    rtol: float = 1e-9,
) -> Verdict:
    """Point (b): every complete window contracts the spread, (18)-(19).

    For each instant k the window is the shortest run k..e-1 of matrices whose union is
    complete; it is closed at the first instant e' >= e with ``t_e' >= t_e + r`` (r the
    delay bound: what agents see lags by up to r) that is still a switching instant of the
    run.  Its factor is ``spread(t_e') / spread(t_k)``, the spread being taken over the delay
    window ``[t - r, t]`` (the instantaneous spread when r = 0).  Windows starting at a spread
    below ``spread_floor`` (default ``1e-9`` of the initial spread) are at consensus and
    skipped.

    A window contracts when its factor is at most ``1 - rtol``: a factor within ``rtol`` of 1
    is no contraction, whichever side of 1 rounding puts it.  The verdict's margin is
    ``1 - rtol - worst factor``; its tolerance is ``rtol``; the witness or counterexample names
    the worst window (``worst_window``, ``worst_factor``) as well as the first that fails.
    """
    # Long on purpose: the window search and its verdict share the spread function and the list of
    # windows.
    ts, xs = np.asarray(t, dtype=np.float64), _states(x)
    tk = np.asarray(switch_times, dtype=np.float64)
    mats = _patterns(matrices)
    r = float(delay_bound)
    hi, lo = _window_extremes(ts, xs, r)
    sample_spread = (hi - lo).max(axis=1)

    def spread(times: NDArray[np.float64]) -> NDArray[np.float64]:
        if r > 0:  # switching instants are samples of the run: read them off exactly
            idx = np.clip(np.searchsorted(ts, times, side="left"), 0, ts.size - 1)
            return np.asarray(sample_spread[idx])
        at = interpolate(ts, xs, times)
        return np.asarray((at.max(axis=1) - at.min(axis=1)).max(axis=1))

    floor = 1e-9 * float(spread(ts[:1])[0]) if spread_floor is None else spread_floor
    windows = [
        (k, int(later[0]))
        for k, end in _shortest_complete_windows(mats)
        if (later := np.flatnonzero(tk >= tk[end] + r - 1e-12)).size
    ]
    factors: NDArray[np.float64] = np.zeros(0)
    if windows:
        starts = np.array([w[0] for w in windows])
        ends = np.array([w[1] for w in windows])
        before, after = spread(tk[starts]), spread(tk[ends])
        live = before > floor
        factors = np.where(live, after / np.where(live, before, 1.0), np.nan)
    checked = [(w, f) for w, f in zip(windows, factors, strict=True) if np.isfinite(f)]
    if not checked:
        return Verdict(
            condition="contraction of the spread (18)-(19)",
            holds=False,
            margin=None,
            tolerance=rtol,
            witness=None,
            counterexample={"first_window": None, "reason": "no complete window to check"},
            message="no complete window with a spread above the floor: nothing was checked",
            no_margin="nothing was checked",
        )
    (wk, wend), worst = max(checked, key=lambda item: item[1])
    limit = 1.0 - rtol
    worst_window = {"worst_window": [wk, wend - 1], "worst_factor": worst}
    failing = [(w, f) for w, f in checked if f > limit]
    if failing:
        (k, end), f = failing[0]
        return Verdict(
            condition="contraction of the spread (18)-(19)",
            holds=False,
            margin=limit - worst,
            tolerance=rtol,
            witness=None,
            counterexample={
                "first_instant": k,
                "first_window": [k, end - 1],
                "factor": f,
                "failing_windows": len(failing),
                **worst_window,
            },
            message=(
                f"no contraction over the complete window of instants {k}..{end - 1}: "
                f"spread factor {f:.6g} > 1 - {rtol:g} ({len(failing)} of {len(checked)} "
                f"windows; worst: instants {wk}..{wend - 1}, factor {worst:.6g})"
            ),
        )
    return Verdict(
        condition="contraction of the spread (18)-(19)",
        holds=True,
        margin=limit - worst,
        tolerance=rtol,
        witness={
            "windows": len(checked),
            "largest_factor": worst,
            "skipped_at_consensus": len(windows) - len(checked),
            "spread_floor": float(floor),
            **worst_window,
        },
        counterexample=None,
        message=(
            f"all {len(checked)} complete windows contract the spread by at least {rtol:g} "
            f"(worst: instants {wk}..{wend - 1}, factor {worst:.6g})"
        ),
    )


def _patterns(matrices: Any) -> list[sp.csr_array]:
    """The matrices S(t_k) as int64 CSR link patterns (1 where S is nonzero): a (K, N, N)
    array or a sequence of K matrices, dense or scipy.sparse."""
    items = (
        matrices
        if isinstance(matrices, Sequence) and not isinstance(matrices, np.ndarray)
        else list(np.asarray(matrices))
    )
    done: dict[int, sp.csr_array] = {}  # a run lists its network's few matrices over and over
    out = []
    for m in items:
        if id(m) not in done:
            csr = sp.csr_array(m)
            csr = sp.csr_array((csr != 0).astype(np.int64))
            csr.eliminate_zeros()
            done[id(m)] = csr
        out.append(done[id(m)])
    return out


def _shortest_complete_windows(matrices: Any) -> list[tuple[int, int]]:
    """For each instant k, ``(k, e)`` with k..e-1 the shortest run of matrices whose union is
    complete, closed by an instant e of the run (``e <= K - 1``); instants with none are left
    out.

    Two pointers: a union only gains links when it grows, so e never decreases as k advances,
    and once some k has no complete window no later k has one.  A window's union depends only on
    which distinct matrices it holds (a run repeats its network's few matrices over and over),
    so the window is kept as a count per distinct matrix, one in or out per step, and each set
    of distinct matrices is checked for completeness once: O(K) steps and one check per set met
    (it was a check per step, and before that O(K^2) checks of unions of up to K matrices);
    memory O(links), never N x N.
    """
    mats = _patterns(matrices)
    size = len(mats)
    out: list[tuple[int, int]] = []
    if size < 2:
        return out
    ids: dict[tuple[bytes, bytes], int] = {}
    distinct: list[sp.csr_array] = []
    which = []
    for mat in mats:
        mat.sort_indices()
        key = (mat.indptr.tobytes(), mat.indices.tobytes())
        if key not in ids:
            ids[key] = len(distinct)
            distinct.append(mat)
        which.append(ids[key])
    held: dict[int, int] = {}  # distinct matrix -> how many times it is in mats[k:end]
    known: dict[frozenset[int], bool] = {}
    end = 0

    def complete() -> bool:
        present = frozenset(held)
        if present not in known:
            union = sp.csr_array(mats[0].shape, dtype=np.int64)
            for i in present:
                union = union + distinct[i]
            union = sp.csr_array((union > 0).astype(np.int8))
            known[present] = check_sequence([union], witness=False).holds
        return known[present]

    def enter(i: int) -> None:
        held[i] = held.get(i, 0) + 1

    for k in range(size - 1):
        while end < k + 1:
            enter(which[end])
            end += 1
        while end < size - 1 and not complete():
            enter(which[end])
            end += 1
        if not complete():
            break
        out.append((k, end))
        held[which[k]] -= 1
        if not held[which[k]]:
            del held[which[k]]
    return out


def check_sign_consensus_lyapunov(
    t: ArrayLike,
    x: ArrayLike,
    switch_times: ArrayLike,
    matrices: ArrayLike,
    *,
    delay_bound: float = 0.0,
) -> Verdict:
    """Both points (a) and (b); the witness or counterexample holds the two verdicts."""
    a = check_extremes_monotone(t, x, delay_bound=delay_bound)
    b = check_contraction(t, x, switch_times, matrices, delay_bound=delay_bound)
    parts = {"monotone": a.to_dict(), "contraction": b.to_dict()}
    holds = a.holds and b.holds
    failed = [p for p, v in (("monotone", a), ("contraction", b)) if not v.holds]
    return Verdict(
        condition="Lyapunov decrease and contraction",
        holds=holds,
        margin=None,
        tolerance=a.tolerance,
        witness=parts if holds else None,
        counterexample=None if holds else {**parts, "first_failure": failed[0]},
        message="; ".join([a.message, b.message]),
        no_margin="two conditions in different units: the margins of `monotone` (state units) "
        "and `contraction` (a factor) are in the witness or counterexample",
    )


def adaptive_lyapunov_identity(
    n_agents: int, n_basis: int = 2, *, symmetric: bool = True
) -> Verdict:
    """Theorem 4 (report (46)-(52)) by sympy: V' - a_0 X~^T (L+B) X~ along (46) under (50)-(51).

    Symbols: M = L + B (symmetric when ``symmetric``, else general), X~, a~, w~, x_i, phi_j,
    a_0, Gamma.  With e = -M X~ (the reading of (47)), the adaptive laws
    ``a~_i' = x_i e_i / Gamma_a_i`` and ``w~_ij' = phi_j e_i / Gamma_w_ij`` and
    ``X~' = a_0 X~ + diag(x) a~ + sum_j phi_j w~_(.j)``; returns whether the remainder
    simplifies to 0 (the remainder is in the witness or counterexample, as a string).
    """
    import sympy

    n, m = n_agents, n_basis
    if symmetric:
        mat = sympy.Matrix(n, n, lambda i, j: sympy.Symbol(f"m{min(i, j)}{max(i, j)}"))
    else:
        mat = sympy.Matrix(n, n, lambda i, j: sympy.Symbol(f"m{i}{j}"))
    xt = sympy.Matrix(sympy.symbols(f"xt0:{n}"))
    at = sympy.Matrix(sympy.symbols(f"at0:{n}"))
    xs = sympy.Matrix(sympy.symbols(f"x0:{n}"))
    phi = sympy.Matrix(sympy.symbols(f"phi0:{m}"))
    wt = sympy.Matrix(n, m, lambda i, j: sympy.Symbol(f"wt{i}_{j}"))
    ga = sympy.symbols(f"ga0:{n}", positive=True)
    gw = sympy.Matrix(n, m, lambda i, j: sympy.Symbol(f"gw{i}_{j}", positive=True))
    a0 = sympy.Symbol("a0")
    e = -mat * xt
    xt_dot = a0 * xt + sympy.diag(*xs) * at + wt * phi
    at_dot = [xs[i] * e[i] / ga[i] for i in range(n)]
    wt_dot = [[phi[j] * e[i] / gw[i, j] for j in range(m)] for i in range(n)]
    v_dot = (xt.T * mat * xt_dot)[0, 0] * sympy.Rational(1, 2) + (xt_dot.T * mat * xt)[
        0, 0
    ] * sympy.Rational(1, 2)
    v_dot += sum(ga[i] * at[i] * at_dot[i] for i in range(n))
    v_dot += sum(gw[i, j] * wt[i, j] * wt_dot[i][j] for i in range(n) for j in range(m))
    remainder = sympy.expand(v_dot - a0 * (xt.T * mat * xt)[0, 0])
    holds = remainder == 0
    name = f"Theorem 4 Lyapunov identity (52), N = {n}, l = {m}, " + (
        "symmetric L + B" if symmetric else "general (directed) L + B"
    )
    return Verdict(
        name,
        bool(holds),
        0.0 if holds else -1.0,
        0.0,
        {"remainder": "0"} if holds else None,
        None if holds else {"remainder": str(remainder)[:2000]},
        "V' = a_0 X~^T (L+B) X~ identically"
        if holds
        else "the identity fails: V' has cross terms in (L+B) - (L+B)^T",
    )


def check_theorem4_conditions(s: ArrayLike, pinning: ArrayLike) -> Verdict:
    """Theorem 4's conditions on S and B: S connected, B non-zero, and L + B symmetric positive
    definite (needed by (52): with a directed S the Lyapunov argument does not apply)."""
    sm = np.asarray(s, dtype=np.float64)
    b = np.asarray(pinning, dtype=np.float64)
    n = sm.shape[0]
    lap = np.diag(sm.sum(axis=1)) - sm
    m = lap + np.diag(b)
    symmetric = bool(np.allclose(sm, sm.T))
    undirected = ((sm + sm.T) > 0).astype(float)
    reach = undirected.copy()
    for _ in range(n):
        reach = ((reach @ undirected) > 0).astype(float)
    connected = bool(reach.all())
    pinned = bool(np.any(b > 0))
    eig = np.linalg.eigvalsh(0.5 * (m + m.T))
    definite = bool(symmetric and eig.min() > 0)
    problems = [
        text
        for ok, text in (
            (connected, "S is not connected"),
            (pinned, "no agent sees the leader (B = 0)"),
            (
                symmetric,
                "S is directed: L + B is not symmetric, so "
                "the identity (52) does not hold and "
                "Theorem 4's proof does not apply",
            ),
            (definite or not symmetric, "L + B is not positive definite"),
        )
        if not ok
    ]
    only_definiteness = problems == ["L + B is not positive definite"]
    return Verdict(
        "Theorem 4 conditions",
        not problems,
        float(eig.min()) if not problems or only_definiteness else None,
        0.0,
        {"smallest_eigenvalue": float(eig.min())} if not problems else None,
        {"problems": problems, "smallest_eigenvalue": float(eig.min())} if problems else None,
        "connected, pinned, L + B symmetric positive definite"
        if not problems
        else "; ".join(problems),
        no_margin=""
        if not problems or only_definiteness
        else "structural conditions fail (" + "; ".join(problems) + ")",
    )


def check_nonincreasing(
    t: ArrayLike, values: ArrayLike, *, rtol: float = 1e-7, name: str = "V non-increasing"
) -> Verdict:
    """A sampled function never rises by more than ``rtol * (1 + |values[0]|)``."""
    ts, v = np.asarray(t, dtype=np.float64), np.asarray(values, dtype=np.float64)
    tol = rtol * (1.0 + abs(float(v[0])))
    held = f"never rose over {v.size} samples ({v[0]:.6g} -> {v[-1]:.6g})"
    return no_rise(name, ts, v, tol, held=held)
