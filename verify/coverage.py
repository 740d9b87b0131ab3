"""Checks of coverage control (report Sec. 6.2): the cost (73) does not increase along the
deployment, and the final configuration is centroidal (80).

The geometry is the checker's own, by a different method from optcoord's polygon clipping:
each robot's cell ``Q ∩ {q : |q - p_i| <= |q - p_j|, j within the communication range}`` is
the intersection of half-planes, found as the points where two boundary lines meet that no
half-plane excludes, in order of their angle about their mean; mass, centroid and the cost
integrand ``1/2 |q - p_i|^2`` are integrated exactly over a triangle fan (uniform
density; another density by :mod:`verify.coverage_density`).
A non-convex Q is first cut into triangles by ear clipping, and a cell is the union of its
convex pieces, one per triangle it meets.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from verify.coverage_density import Density, density_function, density_moments
from verify.inputs import InvalidInput
from verify.verdict import Verdict, no_rise

__all__ = [
    "cell_moments",
    "check_centroidal",
    "check_cost_nonincreasing",
    "coverage_cell_pieces",
    "coverage_cells",
    "coverage_cost",
    "triangulate",
]

FloatArray = NDArray[np.float64]


def _region(region: ArrayLike) -> FloatArray:
    v = np.asarray(region, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3 or not np.isfinite(v).all():
        raise InvalidInput(f"region: expected >= 3 finite (x, y) vertices, got {v.shape}")
    if float(np.abs(v).max()) > 1e150:  # areas multiply two coordinates
        raise InvalidInput("region: coordinates within +-1e150 (their products must not overflow)")
    twice_area = np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
    return v if twice_area > 0 else v[::-1]  # counter-clockwise


def _twice_area(v: FloatArray) -> float:
    return float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))


def _is_convex(v: FloatArray) -> bool:
    e = np.roll(v, -1, axis=0) - v
    f = np.roll(e, -1, axis=0)
    return bool(np.all(e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0] >= -1e-12 * _scale(v)))


def _scale(v: FloatArray) -> float:
    return (1.0 + float(np.abs(v).max())) ** 2


def triangulate(region: ArrayLike) -> list[FloatArray]:
    """Ear clipping of a simple polygon: (3, 2) counter-clockwise triangles covering it.

    An ear is a convex corner whose triangle holds no other vertex of what is left; a simple
    polygon always has one (the two-ears theorem), so ``V - 2`` cuts end it.

    Examples
    --------
    >>> tris = triangulate([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]])  # an L
    >>> len(tris), sum(float(cell_moments(t, [0, 0])[0]) for t in tris)
    (4, 3.0)
    """
    v = _region(region)
    left = list(range(len(v)))
    out = []
    while len(left) > 3:
        for k in range(len(left)):
            a, b, c = (v[left[(k + d) % len(left)]] for d in (-1, 0, 1))
            if _twice_area(np.array([a, b, c])) <= 1e-14 * _scale(v):
                continue  # a reflex or flat corner is no ear
            others = [v[i] for i in left if not any(np.array_equal(v[i], p) for p in (a, b, c))]
            if not any(_in_triangle(p, a, b, c) for p in others):
                out.append(np.array([a, b, c]))
                del left[k]
                break
        else:
            raise InvalidInput("region: no ear to cut; the polygon is not simple")
    out.append(v[left])
    # a polygon whose edges cross still yields triangles, but they do not tile it: the last one
    # turns clockwise, or their areas exceed its signed area (the crossing parts cancel there)
    covered = sum(_twice_area(t) for t in out)
    if _twice_area(out[-1]) <= 0 or abs(covered - _twice_area(v)) > 1e-12 * _scale(v) * len(v):
        raise InvalidInput("region: its triangles overlap; the polygon is not simple")
    return out


def _in_triangle(p: FloatArray, a: FloatArray, b: FloatArray, c: FloatArray) -> bool:
    """p in the closed counter-clockwise triangle abc."""
    return all(
        (q[0] - o[0]) * (p[1] - o[1]) - (q[1] - o[1]) * (p[0] - o[0]) >= 0
        for o, q in ((a, b), (b, c), (c, a))
    )


def _walls(v: FloatArray) -> FloatArray:
    edges = np.roll(v, -1, axis=0) - v
    outward = np.column_stack([edges[:, 1], -edges[:, 0]])
    return np.column_stack([outward, -np.sum(outward * v, axis=1)])  # a . q + b <= 0


def coverage_cell_pieces(
    points: ArrayLike, region: ArrayLike, *, comm_range: float = np.inf
) -> list[list[FloatArray]]:
    """Each robot's cell as a list of convex counter-clockwise pieces: the cell itself in a
    convex Q, its parts in the triangles of :func:`triangulate` otherwise (empty parts left
    out)."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or not np.isfinite(p).all():
        raise InvalidInput(f"points: expected finite (N, 2), got shape {p.shape}")
    v = _region(region)
    pieces = [v] if _is_convex(v) else triangulate(v)
    walls = np.stack([_walls(piece) for piece in pieces])
    cells = []
    for i, pi in enumerate(p):
        near = np.linalg.norm(p - pi, axis=1) <= comm_range
        near[i] = False
        same = np.flatnonzero(near & np.all(p == pi, axis=1))
        if same.size:
            raise InvalidInput(f"points: robots {i} and {int(same[0])} are at the same place")
        a = p[near] - pi
        rows = np.column_stack([a, -np.einsum("kd,kd->k", a, (pi + p[near]) / 2)])
        cells.append([c for c in _intersections(walls, rows) if len(c)])
    return cells


def coverage_cells(
    points: ArrayLike, region: ArrayLike, *, comm_range: float = np.inf
) -> list[FloatArray]:
    """Each robot's cell in a convex Q as counter-clockwise vertices (an empty (0, 2) array if
    it is empty); a non-convex Q is refused (see :func:`coverage_cell_pieces`).

    Examples
    --------
    >>> cells = coverage_cells([[1, 1], [3, 1]], [[0, 0], [4, 0], [4, 2], [0, 2]])
    >>> [round(float(np.ptp(c[:, 0])), 12) for c in cells]
    [2.0, 2.0]
    """
    if not _is_convex(_region(region)):
        raise InvalidInput("region: not convex; its cells are pieces (coverage_cell_pieces)")
    return [
        c[0] if c else np.zeros((0, 2))
        for c in coverage_cell_pieces(points, region, comm_range=comm_range)
    ]


def _moments(
    pieces: list[FloatArray], point: FloatArray, phi: Density | None = None
) -> tuple[float, FloatArray, float]:
    """Mass, centroid and ``int 1/2 |q - p|^2 phi`` of a cell given by its convex pieces
    (``phi`` None: the uniform density, exactly)."""
    parts = [
        cell_moments(c, point) if phi is None else density_moments(c, point, phi) for c in pieces
    ]
    mass = sum(m for m, _, _ in parts)
    if mass <= 0:
        return 0.0, np.full(2, np.nan), 0.0
    centroid = sum(m * c for m, c, _ in parts) / mass
    return mass, np.asarray(centroid), sum(j for _, _, j in parts)


def _intersections(walls: FloatArray, rows: FloatArray) -> list[FloatArray]:
    """For each piece t, the polygon ``{q : a . q + b <= 0}`` of its walls (T, w, 3) and the
    shared rows (k, 3), as rows (a, b): every point where two boundary lines meet and no row
    excludes (beyond rounding), in counter-clockwise order; empty when they span no area."""
    h = np.concatenate([walls, np.broadcast_to(rows, (walls.shape[0], *rows.shape))], axis=1)
    a, b = h[..., :2], h[..., 2]
    i, j = np.triu_indices(h.shape[1], 1)
    ai, aj = a[:, i], a[:, j]
    det = ai[..., 0] * aj[..., 1] - ai[..., 1] * aj[..., 0]
    norms = np.linalg.norm(a, axis=2)
    crossing = np.abs(det) > 1e-14 * norms[:, i] * norms[:, j]
    with np.errstate(divide="ignore", invalid="ignore"):  # parallel pairs are left out below
        # a_i . q = -b_i and a_j . q = -b_j, by Cramer's rule
        x = (-b[:, i] * aj[..., 1] + b[:, j] * ai[..., 1]) / det
        y = (-ai[..., 0] * b[:, j] + aj[..., 0] * b[:, i]) / det
        corners = np.stack([x, y], axis=-1)
        excess = np.einsum("tpd,tmd->tpm", corners, a) + b[:, None, :]
        # rounding allowance per corner and row: relative to the corner's own size
        slack = 1e-10 * (1.0 + np.abs(corners).max(axis=2))[..., None] * norms[:, None, :]
        inside = crossing & np.all(excess <= slack, axis=2)
    return [_ordered(corners[t][inside[t]]) for t in range(h.shape[0])]


def _ordered(corners: FloatArray) -> FloatArray:
    """A convex polygon's corners in counter-clockwise order, by their angle about their mean
    (a corner met by three lines repeats: a zero-length edge, which adds nothing); empty when
    they span no area."""
    if len(corners) < 3:
        return np.zeros((0, 2))
    centre = corners.mean(axis=0)
    angle = np.arctan2(corners[:, 1] - centre[1], corners[:, 0] - centre[0])
    ordered = corners[np.argsort(angle)]
    x, y = ordered[:, 0], ordered[:, 1]
    twice = float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    if twice <= 2e-14 * (1.0 + float(np.abs(ordered).max())) ** 2:
        return np.zeros((0, 2))
    return np.asarray(ordered, dtype=np.float64)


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


def _cost(points: FloatArray, region: ArrayLike, comm_range: float, phi: Density | None) -> float:
    cells = coverage_cell_pieces(points, region, comm_range=comm_range)
    return sum(_moments(c, p, phi)[2] for c, p in zip(cells, points, strict=True))


def coverage_cost(
    points: ArrayLike,
    region: ArrayLike,
    *,
    comm_range: float = np.inf,
    density: str | None = None,
) -> float:
    """The cost (73) ``sum_i int_{V_i} 1/2 |q - p_i|^2 phi(q) dq`` of points (N, 2), with the
    checker's own cells (``density``: an expression in x and y; default uniform)."""
    p = np.asarray(points, dtype=np.float64)
    return float(_cost(p, region, comm_range, _density(density)))


def _density(text: str | None) -> Density | None:
    return None if text is None else density_function(text)


def check_cost_nonincreasing(
    t: ArrayLike,
    points: ArrayLike,
    region: ArrayLike,
    *,
    comm_range: float = np.inf,
    claimed: ArrayLike | None = None,
    rtol: float = 1e-9,
    density: str | None = None,
) -> Verdict:
    """J(t_{k+1}) <= J(t_k) + rtol J(t_0) at every sample, J computed here from the positions.

    Parameters
    ----------
    t : (T,) array_like
    points : (T, N, 2) array_like
        The robots' positions at the samples.
    region : (V, 2) array_like
        The region Q, a simple polygon (convex or not).
    claimed : (T,) array_like, optional
        The costs the deployment reported; each must agree with the checker's to ``rtol``
        relative, else the verdict fails at the first sample that differs.
    density : str, optional
        phi(x, y) as an expression in ``x`` and ``y`` (:mod:`verify.coverage_density`);
        default the uniform density 1.
    """
    ts = np.asarray(t, dtype=np.float64)
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 3 or pts.shape[0] != ts.size or pts.shape[2] != 2:
        raise InvalidInput(f"points: expected ({ts.size}, N, 2), got shape {pts.shape}")
    phi = _density(density)
    j = np.array([_cost(p, region, comm_range, phi) for p in pts])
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
    density: str | None = None,
) -> Verdict:
    """Every robot within ``tolerance`` of the centroid of its own cell, computed here (for
    the density ``density``, an expression in x and y; default uniform)."""
    p = np.asarray(points, dtype=np.float64)
    cells = coverage_cell_pieces(p, region, comm_range=comm_range)
    phi = _density(density)
    centroids = np.array([_moments(c, pi, phi)[1] for c, pi in zip(cells, p, strict=True)])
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
