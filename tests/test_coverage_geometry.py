import numpy as np
import pytest
from scipy.integrate import dblquad

from optcoord.apps.coverage_geometry import (
    ConvexPolygon,
    cell_moments,
    coverage_cost,
    voronoi_cells,
)
from optcoord.errors import DimensionError

SQUARE = ConvexPolygon([[0, 0], [4, 0], [4, 4], [0, 4]])  # the deployment paper's Q, 4 x 4


def test_full_communication_cells_partition_q():
    rng = np.random.default_rng(0)
    p = rng.uniform(0.2, 3.8, (12, 2))
    cells = voronoi_cells(p, SQUARE)
    areas = [cell_moments(c).mass for c in cells]
    assert sum(areas) == pytest.approx(16.0, rel=1e-12)
    # every sample point of Q lies in the cell of its nearest robot
    q = rng.uniform(0, 4, (500, 2))
    nearest = np.argmin(np.linalg.norm(q[:, None] - p[None], axis=-1), axis=1)
    for k in range(12):
        inside = ConvexPolygon(cells[k]).contains(q[nearest == k], tol=1e-9)
        assert inside.all()


def test_limited_range_cells_follow_figures_2_and_3():
    # robot at [2, 1] with 3 neighbours vs 2 (deployment paper Figs. 2-3): fewer neighbours in
    # range make a larger cell, and cells of different robots then overlap
    p = np.array([[2.0, 1.0], [1.0, 3.0], [3.0, 3.0], [3.5, 0.5]])
    full = voronoi_cells(p, SQUARE)
    limited = voronoi_cells(p, SQUARE, comm_range=2.2)  # [3.5, 0.5] is within; others not all
    assert cell_moments(limited[0]).mass > cell_moments(full[0]).mass
    assert sum(cell_moments(c).mass for c in limited) > 16.0  # overlap
    assert sum(cell_moments(c).mass for c in full) == pytest.approx(16.0, rel=1e-12)


def test_uniform_moments_are_exact():
    tri = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]])
    m = cell_moments(tri)
    assert m.mass == pytest.approx(4.5, rel=1e-15)
    np.testing.assert_allclose(m.centroid, [1.0, 1.0], rtol=1e-15)


def test_smooth_density_moments_match_dblquad():
    def phi(x, y):
        return np.exp(-((x - 3.0) ** 2 + (y - 1.0) ** 2)) + 0.1

    cell = voronoi_cells([[1.0, 1.0], [3.0, 2.0], [2.0, 3.5]], SQUARE)[1]
    got = cell_moments(cell, phi)
    xs = cell[:, 0]

    def integral(weight):
        # the cell's y-range at each x, from the polygon edges (independent of the quadrature)
        def bounds(x):
            ys = []
            for a, b in zip(cell, np.roll(cell, -1, axis=0), strict=True):
                if (a[0] - x) * (b[0] - x) <= 0 and a[0] != b[0]:
                    ys.append(a[1] + (b[1] - a[1]) * (x - a[0]) / (b[0] - a[0]))
            return (min(ys), max(ys)) if ys else (0.0, 0.0)

        return dblquad(
            lambda y, x: weight(x, y) * phi(x, y),
            xs.min(),
            xs.max(),
            lambda x: bounds(x)[0],
            lambda x: bounds(x)[1],
            epsabs=1e-13,
            epsrel=1e-12,
        )[0]

    mass = integral(lambda x, y: 1.0)
    mx, my = integral(lambda x, y: x), integral(lambda x, y: y)
    assert got.mass == pytest.approx(mass, rel=1e-8)
    np.testing.assert_allclose(got.moment, [mx, my], rtol=1e-8)
    np.testing.assert_allclose(got.centroid, [mx / mass, my / mass], rtol=1e-8)


def test_coverage_cost_matches_a_sampled_reference():
    p = np.array([[1.0, 1.0], [3.0, 2.0], [2.0, 3.5]])
    cells = voronoi_cells(p, SQUARE)
    # J for a uniform density: sum over cells of int 1/2 |q - p_i|^2 = 1/2 (I_polar about p_i)
    exact = 0.0
    for pi, c in zip(p, cells, strict=True):
        m = cell_moments(c)
        # second moment about the centroid by the polygon formula, then the parallel axis
        x, y = c[:, 0] - m.centroid[0], c[:, 1] - m.centroid[1]
        xn, yn = np.roll(x, -1), np.roll(y, -1)
        cross = x * yn - xn * y
        ixx = np.sum((y**2 + y * yn + yn**2) * cross) / 12
        iyy = np.sum((x**2 + x * xn + xn**2) * cross) / 12
        exact += 0.5 * (ixx + iyy + m.mass * np.sum((m.centroid - pi) ** 2))
    assert coverage_cost(p, cells) == pytest.approx(exact, rel=1e-12)


def test_bad_inputs():
    with pytest.raises(DimensionError, match="convex"):
        ConvexPolygon([[0, 0], [2, 0], [1, 0.2], [2, 2], [0, 2]])
    with pytest.raises(DimensionError, match="same point"):
        voronoi_cells([[1, 1], [1, 1]], SQUARE)
    with pytest.raises(DimensionError):
        voronoi_cells([[1, 1, 1]], SQUARE)
