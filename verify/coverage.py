"""Checks of coverage control (report Sec. 6.2): the cost (73) does not increase along the
deployment, and the final configuration is centroidal (80).

The geometry is the checker's own, by a different method from optcoord's polygon clipping:
each robot's cell ``Q ∩ {q : |q - p_i| <= |q - p_j|, j within the communication range}`` is
the intersection of half-planes, computed by qhull (``scipy.spatial.HalfspaceIntersection``
from a Chebyshev centre found by ``scipy.optimize.linprog``); mass, centroid and the cost
integrand ``1/2 |q - p_i|^2`` are integrated exactly over a triangle fan (uniform density).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection

from verify.inputs import InvalidInput
from verify.verdict import Verdict, no_rise

__all__ = ["cell_moments", "check_centroidal", "check_cost_nonincreasing", "coverage_cells"]

FloatArray = NDArray[np.float64]


def _region(region: ArrayLike) -> FloatArray:
    v = np.asarray(region, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3 or not np.isfinite(v).all():
        raise InvalidInput(f"region: expected >= 3 finite (x, y) vertices, got {v.shape}")
    twice_area = np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
    return v if twice_area > 0 else v[::-1]  # counter-clockwise


def coverage_cells(
    points: ArrayLike, region: ArrayLike, *, comm_range: float = np.inf
) -> list[FloatArray]:
    """Each robot's cell as counter-clockwise vertices (an empty (0, 2) array if it is empty).

    Examples
    --------
    >>> cells = coverage_cells([[1, 1], [3, 1]], [[0, 0], [4, 0], [4, 2], [0, 2]])
    >>> [round(float(np.ptp(c[:, 0])), 12) for c in cells]
    [2.0, 2.0]
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or not np.isfinite(p).all():
        raise InvalidInput(f"points: expected finite (N, 2), got shape {p.shape}")
    v = _region(region)
    edges = np.roll(v, -1, axis=0) - v
    outward = np.column_stack([edges[:, 1], -edges[:, 0]])
    walls = np.column_stack([outward, -np.sum(outward * v, axis=1)])  # a . q + b <= 0
    cells = []
    for i, pi in enumerate(p):
        rows = [walls]
        for j, pj in enumerate(p):
            if j != i and np.linalg.norm(pj - pi) <= comm_range:
                if np.array_equal(pj, pi):
                    raise InvalidInput(f"points: robots {i} and {j} are at the same place")
                a = pj - pi
                rows.append(np.array([[a[0], a[1], -a @ (pi + pj) / 2]]))
        cells.append(_intersection(np.vstack(rows)))
    return cells


def _intersection(halfspaces: FloatArray) -> FloatArray:
    a, b = halfspaces[:, :2], halfspaces[:, 2]
    norms = np.linalg.norm(a, axis=1)
    # Chebyshev centre: max r with a . x + r |a| <= -b
    lp = linprog([0, 0, -1], A_ub=np.column_stack([a, norms]), b_ub=-b, bounds=[(None, None)] * 3)
    if lp.status != 0 or lp.x[2] <= 1e-12 * max(1.0, float(np.abs(b).max())):
        return np.zeros((0, 2))
    corners = HalfspaceIntersection(halfspaces, lp.x[:2]).intersections
    hull = ConvexHull(corners)
    return np.asarray(corners[hull.vertices], dtype=np.float64)  # 2-D hulls are CCW


def cell_moments(cell: ArrayLike, point: ArrayLike) -> tuple[float, FloatArray, float]:
    """Mass (78), centroid (80) and ``int 1/2 |q - p|^2 dq`` of a convex cell (uniform density).

    Exact over the fan of triangles from the first vertex: for a triangle with vertices a, b, c
    (relative to p), ``int |q|^2 = A/6 (|a|^2 + |b|^2 + |c|^2 + a.b + b.c + c.a)``.

    Examples
    --------
    >>> m, c, j = cell_moments([[0, 0], [1, 0], [1, 1], [0, 1]], [0, 0])
    >>> float(m), c.tolist(), round(float(j), 12)   # int (x^2 + y^2)/2 over the unit square
    (1.0, [0.5, 0.5], 0.333333333333)
    """
    v = np.asarray(cell, dtype=np.float64).reshape(-1, 2) - np.asarray(point, dtype=np.float64)
    if len(v) < 3:
        return 0.0, np.full(2, np.nan), 0.0
    a, b, c = v[0], v[1:-1], v[2:]
    areas = 0.5 * ((b[:, 0] - a[0]) * (c[:, 1] - a[1]) - (b[:, 1] - a[1]) * (c[:, 0] - a[0]))
    mass = float(areas.sum())
    centroid = (areas[:, None] * (a + b + c) / 3).sum(axis=0) / mass
    polar = areas / 6 * (a @ a + np.sum(b * b + c * c + b * c, axis=1) + (b + c) @ a)
    return mass, centroid + np.asarray(point, dtype=np.float64), float(0.5 * polar.sum())


def _cost(points: FloatArray, region: ArrayLike, comm_range: float) -> float:
    cells = coverage_cells(points, region, comm_range=comm_range)
    return sum(cell_moments(c, p)[2] for c, p in zip(cells, points, strict=True))


def check_cost_nonincreasing(
    t: ArrayLike,
    points: ArrayLike,
    region: ArrayLike,
    *,
    comm_range: float = np.inf,
    claimed: ArrayLike | None = None,
    rtol: float = 1e-9,
) -> Verdict:
    """J(t_{k+1}) <= J(t_k) + rtol J(t_0) at every sample, J computed here from the positions.

    Parameters
    ----------
    t : (T,) array_like
    points : (T, N, 2) array_like
        The robots' positions at the samples.
    region : (V, 2) array_like
        The convex region Q.
    claimed : (T,) array_like, optional
        The costs the deployment reported; each must agree with the checker's to ``rtol``
        relative, else the verdict fails at the first sample that differs.
    """
    ts = np.asarray(t, dtype=np.float64)
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 3 or pts.shape[0] != ts.size or pts.shape[2] != 2:
        raise InvalidInput(f"points: expected ({ts.size}, N, 2), got shape {pts.shape}")
    j = np.array([_cost(p, region, comm_range) for p in pts])
    name = "coverage cost non-increasing"
    tol = rtol * abs(float(j[0]))
    if claimed is not None:
        c = np.asarray(claimed, dtype=np.float64)
        off = np.abs(c - j) > rtol * np.maximum(1.0, np.abs(j))
        if c.shape != j.shape or off.any():
            k = int(np.argmax(off)) if c.shape == j.shape else 0
            return Verdict(
                name,
                False,
                -float(np.abs(c - j).max()) if c.shape == j.shape else -1.0,
                tol,
                None,
                {"first_time": float(ts[k]), "claimed": float(c.ravel()[k]), "actual": j[k]},
                f"the reported cost {c.ravel()[k]:.10g} at t = {ts[k]:g} is not the cost of "
                f"the positions ({j[k]:.10g})",
            )
    witness = {"samples": int(j.size), "cost_initial": float(j[0]), "cost_final": float(j[-1])}
    held = f"the cost fell from {j[0]:.6g} to {j[-1]:.6g} and never rose"
    return no_rise(name, ts, j, tol, noun="the cost", witness=witness, held=held)


def check_centroidal(
    points: ArrayLike,
    region: ArrayLike,
    *,
    comm_range: float = np.inf,
    tolerance: float = 1e-4,
) -> Verdict:
    """Every robot within ``tolerance`` of the centroid of its own cell, computed here."""
    p = np.asarray(points, dtype=np.float64)
    cells = coverage_cells(p, region, comm_range=comm_range)
    centroids = np.array([cell_moments(c, pi)[1] for c, pi in zip(cells, p, strict=True)])
    dist = np.linalg.norm(p - centroids, axis=1)
    dist = np.where(np.isfinite(dist), dist, np.inf)  # an empty cell has no centroid
    worst = int(np.argmax(dist))
    holds = bool(dist[worst] <= tolerance)
    if not np.isfinite(dist[worst]):  # a robot with an empty cell: no distance to measure
        why = f"robot {worst} has an empty cell: no centroid to be at"
        return Verdict(
            "centroidal configuration",
            False,
            None,
            tolerance,
            None,
            {"first_agent": worst, "distance": None, "centroid": None},
            why,
            no_margin=why,
        )
    return Verdict(
        "centroidal configuration",
        holds,
        float(tolerance - dist[worst]),
        tolerance,
        {"largest_distance": float(dist[worst])} if holds else None,
        None
        if holds
        else {
            "first_agent": worst,
            "distance": float(dist[worst]),
            "centroid": centroids[worst].tolist(),
        },
        f"largest distance to a centroid {dist[worst]:.3g} (robot {worst})",
    )
