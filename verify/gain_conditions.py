"""Check the gain conditions of Theorem 1 ((13)-(15)) and Theorem 2 ((17)-(19)) from numbers.

Given a trajectory (sample times and states), the switching instants, the matrix in force at
each instant and the gains used, recompute for every instant t_k and agent l: the neighbour
values ``x_j(t_k - tau_lj)`` (linear interpolation of the samples; ``x(t_0)`` before t_0), the
case, the bound and the margin ``bound - sum_j alpha_lj``.  Nothing here calls the synthesis.

Readings of the report (docstring of :func:`check_gain_conditions`):

* the inequalities are strict: a total equal to the bound violates;
* case 1 ("any bounded positive value") requires finite gains with a positive total;
* values equal up to rounding (``tie_tolerance``, relative 1e-12) are equal;
* vector states: the total must satisfy the inequality of every coordinate not in case 1;
  an agent in case 1 in every coordinate is in case 1;
* gains must be >= 0, and zero off the links of S(t_k) and on the diagonal.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from verify.inputs import delay_on_links, instant_matrices
from verify.trajectories import interpolate, interpolate_agents
from verify.verdict import Verdict

__all__ = ["CONDITION", "check_gain_conditions", "gain_condition_table"]

CONDITION = "Theorem {theorem} gain conditions"


def gain_condition_table(
    t: ArrayLike,
    x: ArrayLike,
    switch_times: ArrayLike,
    matrices: Any,
    alpha: Any,
    *,
    dwell_upper: float,
    delay: ArrayLike = 0.0,
    theorem: int = 1,
    tie_tolerance: float = 1e-12,
) -> dict[str, NDArray[Any]]:
    """Per instant and agent: ``case`` (K, N, n), ``bound`` (K, N), ``total`` (K, N),
    ``margin`` (K, N) and ``violation`` (K, N) codes (0 none, 1 inequality, 2 case 1 not
    positive, 3 negative gain, 4 gain off the links).

    Works on the links of each instant (memory O(N + links) per instant): ``matrices`` and
    ``alpha`` may be (K, N, N) arrays or sequences of K scipy.sparse matrices."""
    # Long on purpose: the cases, bounds and violation codes of one instant read off the same
    # per-link arrays, in the order of the theorem.
    ts, xs = np.asarray(t, float), np.asarray(x, float)
    xs = xs[:, :, None] if xs.ndim == 2 else xs
    tk = np.asarray(switch_times, float)
    k_count, n, dims = tk.size, xs.shape[1], xs.shape[2]
    s_k = instant_matrices(matrices, k_count, n, "matrices")
    a_k = instant_matrices(alpha, k_count, n, "alpha")
    denominator = dwell_upper
    if theorem != 1:
        denominator = max(dwell_upper, _largest_delay(delay, n))
    case = np.zeros((k_count, n, dims), dtype=np.int8)
    bound = np.full((k_count, n), np.inf)
    total = np.zeros((k_count, n))
    violation = np.zeros((k_count, n), dtype=np.int8)
    margin = np.full((k_count, n), np.inf)
    links: dict[int, tuple[NDArray[np.intp], NDArray[np.intp]]] = {}  # per distinct S
    for k in range(k_count):
        if id(s_k[k]) not in links:
            links[id(s_k[k])] = _links(s_k[k])
        rows, cols = links[id(s_k[k])]
        lag = delay_on_links(delay, rows, cols, n) if theorem != 1 else np.zeros(rows.size)
        own = interpolate(ts, xs, tk[k : k + 1])[0]  # (N, n)
        seen = interpolate_agents(ts, xs, tk[k] - lag, cols)  # x_j(t_k - tau_lj), (E, n)
        me = own[rows]
        scale = tie_tolerance * (1.0 + float(np.abs(own).max()))
        seen = np.where(np.abs(seen - me) <= scale, me, seen)  # equal up to rounding
        has = np.bincount(rows, minlength=n) > 0
        hi, lo = np.full((n, dims), -np.inf), np.full((n, dims), np.inf)
        np.maximum.at(hi, rows, seen)
        np.minimum.at(lo, rows, seen)
        equal = (own == hi) & (own == lo)
        above = ~equal & (own >= hi)
        below = ~equal & ~above & (own <= lo)
        with np.errstate(invalid="ignore"):  # agents without links: inf - inf, masked below
            per = np.where(
                equal,
                np.inf,
                np.where(
                    above,
                    own - lo,
                    np.where(below, hi - own, np.minimum(hi - own, own - lo)),
                ),
            )
        case[k] = np.where(
            has[:, None], np.where(equal, 1, np.where(above, 2, np.where(below, 3, 4))), 0
        )
        bound[k] = np.where(has, (per / denominator).min(axis=1), np.inf)
        gain = a_k[k].tocoo()
        g_rows, g_cols, g_vals = gain.row, gain.col, gain.data
        total[k] = np.bincount(g_rows, weights=g_vals, minlength=n)
        on_link = np.isin(g_rows.astype(np.int64) * n + g_cols, rows.astype(np.int64) * n + cols)
        negative, stray = np.zeros(n), np.zeros(n)
        np.minimum.at(negative, g_rows, g_vals)
        off = ~on_link & (g_vals != 0)
        np.maximum.at(stray, g_rows[off], np.abs(g_vals[off]))
        all_equal = has & np.all(case[k] == 1, axis=1)
        code = violation[k]
        code[has & ~all_equal & ~(total[k] < bound[k])] = 1
        code[all_equal & ~((total[k] > 0) & np.isfinite(total[k]))] = 2
        code[negative < 0] = 3
        code[stray > 0] = 4
        row = np.where(all_equal, np.where(code == 0, np.inf, -1.0), bound[k] - total[k])
        row = np.where(has, row, np.inf)
        # a negative gain, or a gain on a link S(t_k) lacks, is violated by its own size
        row = np.where(code == 3, np.minimum(row, negative), row)
        margin[k] = np.where(code == 4, np.minimum(row, -stray), row)
    return {"case": case, "bound": bound, "total": total, "margin": margin, "violation": violation}


def _links(matrix: sp.csr_array) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """The off-diagonal links (nonzero entries) of S, row by row."""
    coo = matrix.tocoo()
    keep = (coo.data != 0) & (coo.row != coo.col)
    return coo.row[keep].astype(np.intp), coo.col[keep].astype(np.intp)


def _largest_delay(delay: ArrayLike, n: int) -> float:
    """r = the largest tau_lj over l != j (0 for one agent)."""
    tau = np.asarray(delay, dtype=np.float64)
    if tau.ndim == 0:
        return float(tau) if n > 1 else 0.0
    off = tau[~np.eye(n, dtype=bool)] if tau.shape == (n, n) else tau
    return float(off.max(initial=0.0))


_REASONS = {
    1: "total gain not below the bound",
    2: "case 1 needs a positive, finite total",
    3: "negative gain",
    4: "gain on a link absent from S(t_k)",
}


def check_gain_conditions(
    t: ArrayLike,
    x: ArrayLike,
    switch_times: ArrayLike,
    matrices: Any,
    alpha: Any,
    *,
    dwell_upper: float,
    delay: ArrayLike = 0.0,
    theorem: int = 1,
    tie_tolerance: float = 1e-12,
) -> Verdict:
    """Verdict on the gain conditions of Theorem ``theorem`` at every instant and agent.

    Parameters
    ----------
    t : (T,) array_like
        Sample times of the trajectory (including the switching instants, ideally).
    x : (T, N) or (T, N, n) array_like
        States at those times.
    switch_times : (K,) array_like
        The instants t_k.
    matrices : (K, N, N) array_like, or sequence of K (N, N) matrices (scipy.sparse allowed)
        S(t_k).
    alpha : (K, N, N) array_like, or sequence of K (N, N) matrices (scipy.sparse allowed)
        The gains used on [t_k, t_{k+1}).
    dwell_upper : float
        c_upper.
    delay : float or (N, N) array_like
        tau_lj (Theorem 2); ignored under Theorem 1.
    theorem : {1, 2}
    tie_tolerance : float
        Neighbour values within ``tie_tolerance * (1 + max_l |x_l(t_k)|)`` of the agent's own
        count as equal to it (the reading shared with the synthesis: ties up to rounding).

    Returns
    -------
    Verdict
        ``margin``: the smallest ``bound - sum_j alpha_lj`` (gain units) over the instants and
        agents with a finite bound.  Counterexample: ``first_instant``, ``first_time``,
        ``first_agent``, ``total``, ``bound``, ``reason``.
    """
    # Long on purpose: one verdict whose witness and counterexample come from the same per-instant
    # table.
    name = CONDITION.format(theorem=theorem)
    if np.asarray(switch_times).size == 0:
        return Verdict(
            condition=name,
            holds=False,
            margin=None,
            tolerance=0.0,
            witness=None,
            counterexample={"first_instant": None, "reason": "no switching instants"},
            message="no switching instants with gains: nothing was checked",
            no_margin="nothing was checked",
        )
    table = gain_condition_table(
        t,
        x,
        switch_times,
        matrices,
        alpha,
        dwell_upper=dwell_upper,
        delay=delay,
        theorem=theorem,
        tie_tolerance=tie_tolerance,
    )
    margin, violation = table["margin"], table["violation"]
    finite = np.isfinite(margin)
    worst = float(margin[finite].min()) if finite.any() else float("inf")
    bad = np.argwhere(violation > 0)
    cases = table["case"]
    counts = {str(c): int((cases == c).sum()) for c in range(5)}
    if bad.size:
        k, l = (int(v) for v in bad[0])
        tk = float(np.asarray(switch_times, float)[k])
        reason = _REASONS[int(violation[k, l])]
        return Verdict(
            condition=name,
            holds=False,
            margin=min(worst, float(margin[k, l])) if np.isfinite(margin[k, l]) else -1.0,
            tolerance=0.0,
            witness=None,
            counterexample={
                "first_instant": k,
                "first_time": tk,
                "first_agent": l,
                "total": float(table["total"][k, l]),
                "bound": float(table["bound"][k, l]),
                "reason": reason,
                "violations": int(bad.shape[0]),
            },
            message=(
                f"violated at instant {k} (t = {tk:g} s), agent {l}: {reason} "
                f"(total {table['total'][k, l]:.6g}, bound {table['bound'][k, l]:.6g}); "
                f"{bad.shape[0]} violation(s) in all"
            ),
        )
    where = np.unravel_index(np.argmin(np.where(finite, margin, np.inf)), margin.shape)
    return Verdict(
        condition=name,
        holds=True,
        margin=worst if finite.any() else None,
        no_margin=""
        if finite.any()
        else "no bound applied: every agent was equal to all its "
        "neighbours (case 1) or had none, at every instant",
        tolerance=0.0,
        witness={
            "instants": int(margin.shape[0]),
            "agents": int(margin.shape[1]),
            "worst_instant": int(where[0]),
            "worst_agent": int(where[1]),
            "case_counts": counts,
        },
        counterexample=None,
        message=(
            f"held at all {margin.shape[0]} instants for all {margin.shape[1]} agents; "
            f"smallest margin {worst:.6g}"
        ),
    )
