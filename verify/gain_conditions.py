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
from numpy.typing import ArrayLike, NDArray

from verify.trajectories import interpolate
from verify.verdict import Verdict

__all__ = ["CONDITION", "check_gain_conditions", "gain_condition_table"]

CONDITION = "Theorem {theorem} gain conditions"


def gain_condition_table(
    t: ArrayLike,
    x: ArrayLike,
    switch_times: ArrayLike,
    matrices: ArrayLike,
    alpha: ArrayLike,
    *,
    dwell_upper: float,
    delay: ArrayLike = 0.0,
    theorem: int = 1,
    tie_tolerance: float = 1e-12,
) -> dict[str, NDArray[Any]]:
    """Per instant and agent: ``case`` (K, N, n), ``bound`` (K, N), ``total`` (K, N),
    ``margin`` (K, N) and ``violation`` (K, N) codes (0 none, 1 inequality, 2 case 1 not
    positive, 3 negative gain, 4 gain off the links)."""
    ts, xs = np.asarray(t, float), np.asarray(x, float)
    xs = xs[:, :, None] if xs.ndim == 2 else xs
    tk, s_k, a_k = np.asarray(switch_times, float), np.asarray(matrices), np.asarray(alpha, float)
    k_count, n = tk.size, xs.shape[1]
    given = np.asarray(delay, dtype=np.float64)
    tau = np.full((n, n), float(given)) if given.ndim == 0 else given.copy()
    np.fill_diagonal(tau, 0.0)
    if theorem == 1:
        tau = np.zeros((n, n))
    denominator = dwell_upper if theorem == 1 else max(dwell_upper, float(tau.max()))
    own = interpolate(ts, xs, tk)  # (K, N, n)
    links = (s_k != 0) & ~np.eye(n, dtype=bool)[None]
    case = np.zeros((k_count, n, xs.shape[2]), dtype=np.int8)
    bound = np.full((k_count, n), np.inf)
    cols = np.arange(n)
    for k in range(k_count):
        lagged = interpolate(ts, xs, tk[k] - tau)  # (l, j, N, n)
        seen = lagged[np.arange(n)[:, None], cols[None, :], cols[None, :]]  # x_j(t_k - tau_lj)
        for l in range(n):
            nb = np.flatnonzero(links[k, l])
            if nb.size == 0:
                continue
            vals, me = seen[l, nb], own[k, l]
            scale = tie_tolerance * (1.0 + float(np.abs(own[k]).max()))
            vals = np.where(np.abs(vals - me) <= scale, me, vals)  # equal up to rounding
            hi, lo = vals.max(axis=0), vals.min(axis=0)
            per = np.full(me.shape, np.inf)
            for d in range(me.size):
                if me[d] == hi[d] == lo[d]:
                    case[k, l, d] = 1
                elif me[d] >= hi[d]:
                    case[k, l, d], per[d] = 2, (me[d] - lo[d]) / denominator
                elif me[d] <= lo[d]:
                    case[k, l, d], per[d] = 3, (hi[d] - me[d]) / denominator
                else:
                    case[k, l, d] = 4
                    per[d] = min(hi[d] - me[d], me[d] - lo[d]) / denominator
            bound[k, l] = per.min()
    total = a_k.sum(axis=2)
    margin = bound - total
    violation = np.zeros((k_count, n), dtype=np.int8)
    has = links.any(axis=2)
    all_equal = has & np.all(case == 1, axis=2)
    violation[has & ~all_equal & ~(total < bound)] = 1
    violation[all_equal & ~((total > 0) & np.isfinite(total))] = 2
    violation[(a_k < 0).any(axis=2)] = 3
    violation[((a_k != 0) & ~links).any(axis=2)] = 4
    margin = np.where(all_equal, np.where(violation == 0, np.inf, -1.0), margin)
    margin = np.where(has, margin, np.inf)
    # a negative gain, or a gain on a link S(t_k) lacks, is violated by its own size
    negative = np.minimum(a_k, 0.0).min(axis=2)
    stray = np.where(links, 0.0, np.abs(a_k)).max(axis=2)
    margin = np.where(violation == 3, np.minimum(margin, negative), margin)
    margin = np.where(violation == 4, np.minimum(margin, -stray), margin)
    return {"case": case, "bound": bound, "total": total, "margin": margin, "violation": violation}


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
    matrices: ArrayLike,
    alpha: ArrayLike,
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
    matrices : (K, N, N) array_like
        S(t_k).
    alpha : (K, N, N) array_like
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
