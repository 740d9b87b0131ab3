"""Coverage integrals for a density phi(x, y) given as an expression string: the checker's own
reading of the string (:mod:`verify.expressions`) and its own quadrature.

Over a triangle (a, b, c) the collapsed map ``q = a + s (b - a) + s t (c - b)`` has Jacobian
``s |det|``; the s-integral carries that weight exactly with a Gauss-Jacobi rule (weight
``1 + x`` on [-1, 1], ``scipy.special.roots_jacobi``) and the t-integral takes Gauss-Legendre
(the Stroud conical product rule).  The order doubles from 8 until two results agree to
``rtol`` (1e-12 relative by default); a cell is integrated over a fan of its triangles.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from functools import lru_cache

import numpy as np
import sympy
from numpy.typing import ArrayLike, NDArray
from scipy.special import roots_jacobi

from verify.expressions import to_sympy
from verify.inputs import InvalidInput

__all__ = ["Density", "density_function", "density_moments"]

FloatArray = NDArray[np.float64]
Density = Callable[[FloatArray, FloatArray], FloatArray]

MAX_ORDER = 128
"""The highest order tried; a density not resolved by then is refused."""


def density_function(text: str) -> Density:
    """phi(x, y), vectorised, from an expression in ``x`` and ``y``."""
    x, y = sympy.symbols("x y", real=True)
    expr = to_sympy(text, {"x": x, "y": y}, key="density")
    fn = sympy.lambdify((x, y), expr, modules="numpy")

    def phi(px: FloatArray, py: FloatArray) -> FloatArray:
        with np.errstate(all="ignore"):
            return np.broadcast_to(np.asarray(fn(px, py), dtype=np.float64), px.shape)

    return phi


@lru_cache(maxsize=16)
def _rule(order: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(s, t, w) of the conical product rule on the unit square, weights including s."""
    xj, wj = roots_jacobi(order, 0.0, 1.0)
    xg, wg = np.polynomial.legendre.leggauss(order)
    s, ws = (xj + 1) / 2, wj / 4
    t, wt = (xg + 1) / 2, wg / 2
    ss, tt = np.meshgrid(s, t, indexing="ij")
    return ss.ravel(), tt.ravel(), np.outer(ws, wt).ravel()


def _integrals(cell: FloatArray, point: FloatArray, phi: Density, order: int) -> FloatArray:
    """(mass, first moment x, y, int 1/2 |q - p|^2 phi) over the fan of ``cell``."""
    s, t, w = _rule(order)
    total = np.zeros(4)
    a = cell[0]
    for b, c in itertools.pairwise(cell[1:]):
        det = abs((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]))
        q = a + s[:, None] * (b - a) + (s * t)[:, None] * (c - b)
        f = phi(q[:, 0], q[:, 1])
        if not np.all(np.isfinite(f)) or np.any(f < 0):
            raise InvalidInput("density: expected finite values >= 0 over the region")
        half = 0.5 * np.sum((q - point) ** 2, axis=1)
        total += det * np.array([w @ f, w @ (f * q[:, 0]), w @ (f * q[:, 1]), w @ (f * half)])
    return total


def density_moments(
    cell: ArrayLike, point: ArrayLike, phi: Density, *, rtol: float = 1e-12
) -> tuple[float, FloatArray, float]:
    """Mass, centroid and ``int 1/2 |q - p|^2 phi dq`` of a convex cell for the density phi.

    Examples
    --------
    >>> m, c, j = density_moments([[0, 0], [1, 0], [1, 1], [0, 1]], [0, 0], density_function("x"))
    >>> round(m, 14), np.round(c, 14).tolist(), round(j, 14)  # int x (x^2 + y^2)/2 = 1/8 + 1/12
    (0.5, [0.66666666666667, 0.5], 0.20833333333333)
    """
    v = np.asarray(cell, dtype=np.float64).reshape(-1, 2)
    p = np.asarray(point, dtype=np.float64)
    if len(v) < 3:
        return 0.0, np.full(2, np.nan), 0.0
    order, previous = 8, _integrals(v, p, phi, 8)
    while True:
        order *= 2
        current = _integrals(v, p, phi, order)
        scale = max(float(np.abs(current).max()), 1e-300)
        if float(np.abs(current - previous).max()) <= rtol * scale:
            break
        if order >= MAX_ORDER:
            raise InvalidInput(f"density: not resolved to {rtol:g} by order {MAX_ORDER}")
        previous = current
    mass = float(current[0])
    centroid = current[1:3] / mass if mass > 0 else np.full(2, np.nan)
    return mass, np.asarray(centroid), float(current[3])
