"""Coverage with a sensing radius r_s (Cortés, Martínez & Bullo, "Spatially-
distributed coverage optimization and control with limited-range interactions", 2005).

A robot senses only the disc B(p_i, r_s): its cell is ``W_i = V_i ∩ B(p_i, r_s)``, a convex
polygon cut by a circle (not a polygon), and the cost is the limited-range coverage cost::

    J_r = sum_i int_{V_i} 1/2 min(|q - p_i|^2, r_s^2) phi(q) dq,

whose gradient is ``-M_{W_i} (C_{W_i} - p_i)``: the gradient law (77) with the moments of W_i.
With a communication range r_c >= 2 r_s the neighbours within r_c give V_i ∩ B(p_i, r_s)
exactly (a robot beyond 2 r_s cannot cut the disc).

Integrals over W_i are taken in polar coordinates around the disc's centre c: the ray
c + r e(theta) meets the convex polygon in one interval [a(theta), b(theta)], cut to
[a, min(b, r_s)].  theta is split where the active edge or the circle changes (directions of
the vertices, of the edges' normals +- pi/2, and where an edge crosses the circle), so each
piece is smooth; Gauss-Legendre rules in theta and r, their order doubled until two successive
results agree to ``rtol`` (1e-10 relative by default), as for
:func:`~optcoord.apps.coverage_geometry.cell_moments`.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.apps.coverage_geometry import CellMoments, Density, Polygon, cell_moments
from optcoord.errors import DimensionError

__all__ = ["sensed_cell_moments", "sensed_coverage_cost"]

FloatArray = NDArray[np.float64]
Integrand = Callable[[FloatArray], FloatArray]


def _edges(poly: FloatArray, centre: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Outward normals n_k (K, 2) and slacks s_k = h_k - n_k . c of a CCW convex polygon."""
    nxt = np.roll(poly, -1, axis=0)
    d = nxt - poly
    normals = np.column_stack([d[:, 1], -d[:, 0]])
    return normals, np.einsum("kd,kd->k", normals, poly) - normals @ centre


def _limits(
    theta: FloatArray, normals: FloatArray, slack: FloatArray, radius: float
) -> tuple[FloatArray, FloatArray]:
    """a(theta), min(b(theta), radius) along each ray (empty rays have a >= b)."""
    e = np.column_stack([np.cos(theta), np.sin(theta)])
    dot = e @ normals.T  # (T, K)
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = slack[None, :] / dot
    upper = np.where(dot > 0, bound, np.inf).min(axis=1)
    lower = np.where(dot < 0, bound, -np.inf).max(axis=1)
    parallel_out = np.any((dot == 0) & (slack[None, :] < 0), axis=1)
    a = np.maximum(lower, 0.0)
    b = np.minimum(upper, radius)
    b = np.where(parallel_out, a, b)
    return a, b


def _breakpoints(poly: FloatArray, centre: FloatArray, radius: float) -> FloatArray:
    """Angles in [0, 2 pi] between which the active constraints of every ray are fixed."""
    normals, slack = _edges(poly, centre)
    rel = poly - centre
    angles = [np.arctan2(rel[:, 1], rel[:, 0])]
    phi = np.arctan2(normals[:, 1], normals[:, 0])
    angles += [phi + np.pi / 2, phi - np.pi / 2]
    ratio = slack / (radius * np.linalg.norm(normals, axis=1))
    inside = np.abs(ratio) <= 1.0
    spread = np.arccos(np.clip(ratio[inside], -1.0, 1.0))
    angles += [phi[inside] + spread, phi[inside] - spread]
    flat = np.mod(np.concatenate(angles), 2 * np.pi)
    return np.unique(np.concatenate([[0.0, 2 * np.pi], flat]))


def _polar_integral(
    poly: FloatArray, centre: FloatArray, radius: float, fn: Integrand, order: int
) -> FloatArray:
    """int over poly ∩ B(centre, radius) of fn(points (P, 2)) -> (P, k), polar Gauss rules."""
    normals, slack = _edges(poly, centre)
    x, w = np.polynomial.legendre.leggauss(order)
    cuts = _breakpoints(poly, centre, radius)
    total: FloatArray | float = 0.0
    for t0, t1 in itertools.pairwise(cuts):
        if t1 - t0 <= 1e-15:
            continue
        theta = 0.5 * (t1 - t0) * x + 0.5 * (t1 + t0)
        wt = 0.5 * (t1 - t0) * w
        a, b = _limits(theta, normals, slack, radius)
        keep = b > a
        if not keep.any():
            continue
        theta, wt, a, b = theta[keep], wt[keep], a[keep], b[keep]
        r = 0.5 * (b - a)[:, None] * x[None, :] + 0.5 * (b + a)[:, None]  # (T, R)
        wr = 0.5 * (b - a)[:, None] * w[None, :]
        e = np.column_stack([np.cos(theta), np.sin(theta)])
        pts = centre + r[:, :, None] * e[:, None, :]  # (T, R, 2)
        values = fn(pts.reshape(-1, 2)).reshape(r.shape[0], r.shape[1], -1)
        total = total + np.einsum("t,tr,tr,trk->k", wt, wr, r, values)
    return np.asarray(total, dtype=np.float64)


def _converged(
    poly: FloatArray, centre: FloatArray, radius: float, fn: Integrand, rtol: float, top: int
) -> tuple[FloatArray, float]:
    order, previous = 8, _polar_integral(poly, centre, radius, fn, 8)
    error = np.inf
    while order < top:
        order *= 2
        current = _polar_integral(poly, centre, radius, fn, order)
        scale = max(float(np.abs(current).max()), 1e-300)
        error = float(np.abs(current - previous).max()) / scale
        previous = current
        if error <= rtol:
            break
    return previous, error


def _checked(cell: ArrayLike, centre: ArrayLike, radius: float) -> tuple[FloatArray, FloatArray]:
    poly = np.asarray(cell, dtype=np.float64).reshape(-1, 2)
    c = np.asarray(centre, dtype=np.float64).ravel()
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise DimensionError(f"centre: expected a finite (x, y), got {c.shape}")
    if not (radius > 0):
        raise DimensionError(f"sensing_range: expected a number > 0, got {radius}")
    return poly, c


def sensed_cell_moments(
    cell: ArrayLike,
    centre: ArrayLike,
    radius: float,
    density: Density | None = None,
    *,
    rtol: float = 1e-10,
    max_order: int = 128,
) -> CellMoments:
    """Mass, first moment and centroid of ``cell ∩ B(centre, radius)`` for ``density(x, y)``
    (None: uniform 1); ``error_estimate`` is the last relative difference of the doubling.

    ``cell`` is a convex polygon (V, 2), counter-clockwise (a Voronoi cell of
    :func:`~optcoord.apps.coverage_geometry.voronoi_cells`); an infinite radius is the polygon.
    """
    poly, c = _checked(cell, centre, radius)
    if poly.shape[0] < 3:
        return CellMoments(0.0, np.zeros(2), np.full(2, np.nan), 0.0)
    if not np.isfinite(radius):
        return cell_moments(poly, density, rtol=rtol)

    def fn(q: FloatArray) -> FloatArray:
        phi = np.ones(q.shape[0]) if density is None else np.asarray(density(q[:, 0], q[:, 1]))
        return np.column_stack([phi, phi * q[:, 0], phi * q[:, 1]])

    values, error = _converged(poly, c, radius, fn, rtol, max_order)
    mass, moment = float(values[0]), np.asarray(values[1:])
    centroid = moment / mass if mass > 0 else np.full(2, np.nan)
    return CellMoments(mass, moment, np.asarray(centroid), error)


def sensed_coverage_cost(
    positions: ArrayLike,
    cells: list[FloatArray],
    radius: float,
    region: Polygon,
    density: Density | None = None,
) -> float:
    """``J_r = sum_i int_{V_i} 1/2 min(|q - p_i|^2, r_s^2) phi dq`` (see the module
    docstring) for a finite radius, as ``sum_i int_{V_i ∩ B(p_i, r_s)} 1/2 (|q - p_i|^2 - r_s^2)
    phi dq + 1/2 r_s^2 int_Q phi dq``: the true Voronoi cells partition Q, and the sensed parts
    are exact from the neighbours within 2 r_s, so this is the cost even with a limited
    communication range r_c >= 2 r_s."""
    if not np.isfinite(radius):
        raise DimensionError("sensing_range: the limited-range cost needs a finite radius")
    p = np.asarray(positions, dtype=np.float64)
    total = 0.5 * radius**2 * cell_moments(region.vertices, density).mass
    for pi, cell in zip(p, cells, strict=True):
        poly, c = _checked(cell, pi, radius)
        if poly.shape[0] < 3:
            continue

        def fn(q: FloatArray, c: FloatArray = c) -> FloatArray:
            phi = np.ones(q.shape[0]) if density is None else np.asarray(density(q[:, 0], q[:, 1]))
            return np.asarray((0.5 * (np.sum((q - c) ** 2, axis=1) - radius**2) * phi)[:, None])

        inside, _ = _converged(poly, c, radius, fn, 1e-12, 128)
        total += float(inside[0])
    return total
