"""Geometry of coverage control (report Sec. 6.2, deployment paper (2)-(10)).

* The region Q: a simple polygon (:class:`Polygon`, convex or not; :class:`ConvexPolygon` when
  it must be convex).
* Each robot's Voronoi cell (72) computed **only from the robots within its communication
  range** r_c, clipped to Q: ``V_i = Q ∩ {q : |q - p_i| <= |q - p_j|, j in N_i}``.  With a
  limited range the cells of different robots can overlap or leave gaps (deployment paper,
  Figures 2-3).  Each half-plane is an exact Sutherland-Hodgman clip.  In a non-convex Q a
  cell may fall apart into pieces: the clip then returns one closed vertex list whose pieces
  are joined along the clipping line by edges of zero width, which add nothing to any integral.
* Mass, first moment and centroid (78)-(80): exact polygon formulas (Green's theorem) for a
  uniform density; for a smooth density phi(q) a fan of signed triangles from the first vertex
  (exact for any closed polygon, convex or not), each triangle mapped to the square (Duffy)
  with tensor Gauss-Legendre rules, the order doubled until two successive results agree to
  the requested tolerance (1e-10 relative by default).
* The coverage cost (73) ``J = sum_i int_{V_i} 1/2 |q - p_i|^2 phi(q) dq``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.errors import DimensionError

__all__ = [
    "MAX_COORDINATE",
    "CellMoments",
    "ConvexPolygon",
    "Polygon",
    "cell_moments",
    "coverage_cost",
    "voronoi_cells",
]

FloatArray = NDArray[np.float64]

MAX_COORDINATE = 1e150
"""The largest size of a polygon's coordinate: areas and turns multiply two of them."""

Density = Callable[[FloatArray, FloatArray], FloatArray]


@dataclass(frozen=True)
class Polygon:
    """A simple polygon (convex or not) with counter-clockwise vertices (V, 2); validated.

    Raises
    ------
    DimensionError
        Fewer than 3 finite vertices, zero area, two vertices at one point, or two edges that
        cross or touch away from their shared vertex (the polygon is not simple).
    """

    vertices: FloatArray

    def __init__(self, vertices: ArrayLike) -> None:
        v = np.asarray(vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3 or not np.all(np.isfinite(v)):
            raise DimensionError(f"polygon: expected >= 3 finite (x, y) vertices, got {v.shape}")
        if float(np.abs(v).max()) > MAX_COORDINATE:
            raise DimensionError(
                f"polygon: coordinates within +-{MAX_COORDINATE:g} (their products must not "
                f"overflow), got {float(np.abs(v).max()):g}"
            )
        crossing = _crossing_edges(v)
        if crossing is not None:
            a, b = crossing
            raise DimensionError(
                f"polygon: edges {a} and {b} (from vertex {a} and from vertex {b}) cross or "
                "touch: the region must be a simple polygon"
            )
        if _signed_area(v) < 0:
            v = v[::-1]
        if _signed_area(v) <= 0:
            raise DimensionError("polygon: the region Q must have non-zero area")
        object.__setattr__(self, "vertices", v)

    @property
    def area(self) -> float:
        return float(_signed_area(self.vertices))

    @property
    def convex(self) -> bool:
        """Whether no vertex turns clockwise."""
        return bool(np.all(_turns(self.vertices) >= -_scale_tol(self.vertices)))

    def contains(self, points: ArrayLike, *, tol: float = 1e-12) -> NDArray[np.bool_]:
        """Whether each point (P, 2) lies in the polygon (boundary within ``tol`` included):
        the crossing-number rule, with the points within ``tol`` of an edge counted in."""
        p = np.atleast_2d(np.asarray(points, dtype=np.float64))
        v, w = self.vertices, np.roll(self.vertices, -1, axis=0)
        x, y = p[:, None, 0], p[:, None, 1]
        straddles = (v[None, :, 1] > y) != (w[None, :, 1] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            at_x = v[None, :, 0] + (y - v[None, :, 1]) * (w[None, :, 0] - v[None, :, 0]) / (
                w[None, :, 1] - v[None, :, 1]
            )
        inside = (np.sum(straddles & (x < at_x), axis=1) % 2) == 1
        return np.asarray(inside | (_edge_distance(p, v, w) <= tol))


@dataclass(frozen=True, init=False)
class ConvexPolygon(Polygon):
    """A convex polygon with counter-clockwise vertices (V, 2); validated."""

    def __init__(self, vertices: ArrayLike) -> None:
        super().__init__(vertices)
        if not self.convex:
            raise DimensionError("polygon: the region Q must be convex with non-zero area")


def _turns(v: FloatArray) -> FloatArray:
    edges = np.roll(v, -1, axis=0) - v
    nxt = np.roll(edges, -1, axis=0)
    return np.asarray(edges[:, 0] * nxt[:, 1] - edges[:, 1] * nxt[:, 0])


def _scale_tol(v: FloatArray) -> float:
    return 1e-12 * float(np.abs(v).max() + 1) ** 2


def _edge_distance(p: FloatArray, v: FloatArray, w: FloatArray) -> FloatArray:
    """(P,): each point's distance to the nearest edge [v_k, w_k]."""
    d = w - v
    length2 = np.maximum(np.sum(d * d, axis=1), 1e-300)
    s = np.clip(np.einsum("pkd,kd->pk", p[:, None, :] - v[None], d) / length2, 0.0, 1.0)
    nearest = v[None] + s[..., None] * d[None]
    return np.asarray(np.linalg.norm(p[:, None, :] - nearest, axis=2).min(axis=1))


def _crossing_edges(v: FloatArray) -> tuple[int, int] | None:
    """The first pair of edges (by their first vertices) that meet other than at a vertex
    they share, or None: edges k and m meet when each one's ends are not strictly on one side
    of the other (orientation tests with the scale's tolerance)."""
    n = v.shape[0]
    a, b = v, np.roll(v, -1, axis=0)
    tol = _scale_tol(v)

    def side(p: FloatArray, q: FloatArray, r: FloatArray) -> FloatArray:
        return np.asarray(
            (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
            - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])
        )

    for k in range(n):
        m = np.arange(k + 1, n)
        m = m[(m != (k + 1) % n) & ((m + 1) % n != k)]  # not the neighbouring edges
        if m.size == 0:
            continue
        s1, s2 = side(a[k], b[k], a[m]), side(a[k], b[k], b[m])
        s3, s4 = side(a[m], b[m], a[k]), side(a[m], b[m], b[k])
        meet = (s1 * s2 <= tol * tol) & (s3 * s4 <= tol * tol)
        # collinear edges far apart are not meeting: their boxes must overlap too
        lo, hi = np.minimum(a[m], b[m]), np.maximum(a[m], b[m])
        own_lo, own_hi = np.minimum(a[k], b[k]), np.maximum(a[k], b[k])
        meet &= np.all((lo <= own_hi + tol) & (hi >= own_lo - tol), axis=1)
        if np.any(meet):
            return k, int(m[np.argmax(meet)])
    if len(np.unique(v, axis=0)) < n:
        first = next(i for i in range(n) if np.any(np.all(v[i + 1 :] == v[i], axis=1)))
        return first, first
    return None


def _signed_area(v: FloatArray) -> float:
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _clip(poly: FloatArray, normal: FloatArray, offset: float) -> FloatArray:
    """Sutherland-Hodgman: keep {q : normal . q <= offset} of a polygon (of a non-convex one,
    the pieces joined along the line by zero-width edges)."""
    if poly.shape[0] == 0:
        return poly
    side = poly @ normal - offset
    out = []
    for k in range(poly.shape[0]):
        a, b = poly[k], poly[(k + 1) % poly.shape[0]]
        sa, sb = side[k], side[(k + 1) % poly.shape[0]]
        if sa <= 0:
            out.append(a)
        if (sa < 0 < sb) or (sb < 0 < sa):
            out.append(a + (b - a) * (sa / (sa - sb)))
    return np.asarray(out).reshape(-1, 2)


def voronoi_cells(
    positions: ArrayLike, region: Polygon, *, comm_range: float = np.inf
) -> list[FloatArray]:
    """Each robot's Voronoi cell from the robots within ``comm_range`` of it, clipped to Q.

    Returns one (V_i, 2) counter-clockwise vertex array per robot (possibly with 0 vertices if
    a robot outside Q has an empty cell).  In a non-convex Q a cell of several pieces is one
    vertex list whose pieces are joined by zero-width edges (see the module docstring); every
    integral of this module is exact over it.  Robots at the same position are an error.
    """
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or not np.all(np.isfinite(p)):
        raise DimensionError(f"positions: expected finite (N, 2), got {p.shape}")
    if not (comm_range > 0):
        raise DimensionError(f"comm_range: expected a number > 0, got {comm_range}")
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
    if np.any((d == 0) & ~np.eye(len(p), dtype=bool)):
        raise DimensionError("positions: two robots at the same point have no Voronoi boundary")
    cells = []
    for i in range(p.shape[0]):
        poly = region.vertices.copy()
        for j in np.flatnonzero((d[i] <= comm_range) & (np.arange(len(p)) != i)):
            normal = p[j] - p[i]  # keep the side nearer to p_i
            poly = _clip(poly, normal, float(normal @ (p[i] + p[j]) / 2))
        cells.append(poly)
    return cells


@dataclass(frozen=True)
class CellMoments:
    """Mass (78), first moment (79) and centroid (80) of one cell."""

    mass: float
    moment: FloatArray
    centroid: FloatArray
    error_estimate: float


def _triangle_rule(order: int) -> tuple[FloatArray, FloatArray]:
    """Points (K, 2) in the reference triangle (0,0),(1,0),(0,1) and weights (sum 1/2): the
    Duffy map of an order x order Gauss-Legendre square rule."""
    x, w = np.polynomial.legendre.leggauss(order)
    s, ws = (x + 1) / 2, w / 2
    u, v = np.meshgrid(s, s, indexing="ij")
    wu, wv = np.meshgrid(ws, ws, indexing="ij")
    points = np.column_stack([u.ravel(), (v * (1 - u)).ravel()])
    weights = (wu * wv * (1 - u)).ravel()
    return points, weights


def _integrate(poly: FloatArray, fn: Callable[[FloatArray], FloatArray], order: int) -> FloatArray:
    """int over the polygon of fn(points) -> (P, k) values, by a triangle fan."""
    ref, w = _triangle_rule(order)
    total = 0.0
    for k in range(1, poly.shape[0] - 1):
        a, b, c = poly[0], poly[k], poly[k + 1]
        # signed: the fan of a non-convex (counter-clockwise) polygon cancels where it overlaps
        jac = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])
        pts = a + ref[:, :1] * (b - a) + ref[:, 1:] * (c - a)
        total = total + jac * (w[:, None] * fn(pts)).sum(axis=0)
    return np.asarray(total, dtype=np.float64)


def cell_moments(
    cell: ArrayLike, density: Density | None = None, *, rtol: float = 1e-10, max_order: int = 64
) -> CellMoments:
    """Mass, first moment and centroid of a counter-clockwise cell (convex, or a clipped piece
    of a non-convex region) for ``density(x, y)`` (vectorised).

    ``density=None`` is the uniform density 1, integrated exactly.  Otherwise the quadrature
    order doubles from 8 until mass and moment agree to ``rtol``; ``error_estimate`` is the
    last difference (relative).  A cell of zero mass has a NaN centroid.
    """
    poly = np.asarray(cell, dtype=np.float64).reshape(-1, 2)
    if poly.shape[0] < 3:
        return CellMoments(0.0, np.zeros(2), np.full(2, np.nan), 0.0)
    if density is None:
        x, y = poly[:, 0], poly[:, 1]
        xn, yn = np.roll(x, -1), np.roll(y, -1)
        cross = x * yn - xn * y
        mass = 0.5 * float(cross.sum())
        moment = np.array([float(((x + xn) * cross).sum()), float(((y + yn) * cross).sum())]) / 6
        centroid = moment / mass if mass > 0 else np.full(2, np.nan)
        return CellMoments(mass, moment, centroid, 0.0)

    def fn(q: FloatArray) -> FloatArray:
        phi = np.asarray(density(q[:, 0], q[:, 1]), dtype=np.float64)
        return np.column_stack([phi, phi * q[:, 0], phi * q[:, 1]])

    order, previous = 8, _integrate(poly, fn, 8)
    error = np.inf
    while order < max_order:
        order *= 2
        current = _integrate(poly, fn, order)
        scale = max(float(np.abs(current).max()), 1e-300)
        error = float(np.abs(current - previous).max()) / scale
        previous = current
        if error <= rtol:
            break
    mass, moment = float(previous[0]), previous[1:]
    centroid = moment / mass if mass > 0 else np.full(2, np.nan)
    return CellMoments(mass, np.asarray(moment), np.asarray(centroid), error)


def coverage_cost(
    positions: ArrayLike, cells: list[FloatArray], density: Density | None = None
) -> float:
    """The coverage cost (73), each robot integrating over its own cell."""
    p = np.asarray(positions, dtype=np.float64)
    total = 0.0
    for pi, cell in zip(p, cells, strict=True):
        poly = np.asarray(cell).reshape(-1, 2)
        if poly.shape[0] < 3:
            continue

        def fn(q: FloatArray, pi: FloatArray = pi) -> FloatArray:
            phi = 1.0 if density is None else np.asarray(density(q[:, 0], q[:, 1]))
            return np.asarray((0.5 * np.sum((q - pi) ** 2, axis=1) * phi)[:, None])

        # exact for the uniform density (a degree-2 polynomial) with order 4
        total += float(_integrate(poly, fn, 4 if density is None else 32)[0])
    return total
