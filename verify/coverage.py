"""Checks of coverage control (report Sec. 6.2): the cost (73) does not increase along the
deployment, and the final configuration is centroidal."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from verify.verdict import Verdict

__all__ = ["check_centroidal", "check_cost_nonincreasing"]


def check_cost_nonincreasing(t: ArrayLike, cost: ArrayLike, *, rtol: float = 1e-9) -> Verdict:
    """J(t_{k+1}) <= J(t_k) + rtol * J(t_0) at every sampling instant."""
    ts, j = np.asarray(t, dtype=np.float64), np.asarray(cost, dtype=np.float64)
    tol = rtol * abs(float(j[0]))
    rise = np.diff(j)
    worst = float(rise.max(initial=-np.inf))
    if worst > tol:
        k = int(np.argmax(rise > tol))
        return Verdict(
            "coverage cost non-increasing",
            False,
            -worst,
            tol,
            None,
            {"first_time": float(ts[k + 1]), "rise": float(rise[k])},
            f"the cost rose by {rise[k]:.3g} at t = {ts[k + 1]:g}",
        )
    return Verdict(
        "coverage cost non-increasing",
        True,
        -worst,
        tol,
        {"samples": int(j.size), "cost_initial": float(j[0]), "cost_final": float(j[-1])},
        None,
        f"the cost fell from {j[0]:.6g} to {j[-1]:.6g} and never rose",
    )


def check_centroidal(
    points: ArrayLike, centroids: ArrayLike, *, tolerance: float = 1e-4
) -> Verdict:
    """Every robot within ``tolerance`` of its cell's centroid."""
    p, c = np.asarray(points, dtype=np.float64), np.asarray(centroids, dtype=np.float64)
    dist = np.linalg.norm(p - c, axis=1)
    worst = int(np.argmax(dist))
    holds = bool(dist[worst] <= tolerance)
    return Verdict(
        "centroidal configuration",
        holds,
        float(tolerance - dist[worst]),
        tolerance,
        {"largest_distance": float(dist[worst])} if holds else None,
        None if holds else {"first_agent": worst, "distance": float(dist[worst])},
        f"largest distance to a centroid {dist[worst]:.3g} (robot {worst})",
    )
