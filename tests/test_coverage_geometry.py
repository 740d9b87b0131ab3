import warnings

import numpy as np
import pytest
from scipy.integrate import dblquad
from scipy.special import erf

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


def dented_square(depth):
    """The square [0, 10]^2 with its top edge dented inwards by ``depth`` at x = 5: the turn
    there is -10 * depth; the convexity tolerance is 1e-12 * (1 + max|v|)^2 = 1.21e-10."""
    return [[0, 0], [10, 0], [10, 10], [5, 10 - depth], [0, 10]]


def test_convexity_tolerance_is_relative_to_the_polygon_size():
    ConvexPolygon(dented_square(0.0))  # a collinear vertex is convex
    ConvexPolygon(dented_square(1.0e-11))  # turn -1.0e-10: within rounding of convex
    for depth in (1.3e-11, 1e-3):
        with pytest.raises(DimensionError, match="must be convex with non-zero area"):
            ConvexPolygon(dented_square(depth))
    with pytest.raises(DimensionError, match="must have non-zero area"):
        ConvexPolygon([[0, 0], [1, 1], [2, 2]])  # collinear: no area


def test_polygon_orientation_area_and_shape_checks():
    clockwise = ConvexPolygon([[0, 0], [0, 2], [3, 2], [3, 0]])
    assert clockwise.vertices.tolist() == [[3, 0], [3, 2], [0, 2], [0, 0]]  # reversed to ccw
    assert clockwise.area == 6.0 and clockwise.vertices.dtype == np.float64
    assert ConvexPolygon([[0, 0], [4, 0], [0, 3]]).area == 6.0
    for bad in ([[0, 0], [1, 0]], [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0], [1, 0], [0, np.nan]]):
        with pytest.raises(
            DimensionError, match=r"polygon: expected >= 3 finite \(x, y\) vertices"
        ):
            ConvexPolygon(bad)


def test_contains_includes_the_boundary_point_by_point():
    points = [[2, 2], [4, 2], [0, 0], [4.001, 2], [2, -1e-9]]
    assert SQUARE.contains(points).tolist() == [True, True, True, False, False]
    assert SQUARE.contains(points, tol=1e-8).tolist() == [True, True, True, False, True]


def test_a_bisector_through_vertices_keeps_them_exactly_once():
    """Robots at (0, 4) and (4, 0): the bisector is the diagonal through (0, 0) and (4, 4)."""
    cells = voronoi_cells([[0, 4], [4, 0]], SQUARE)
    assert [c.tolist() for c in cells] == [[[0, 0], [4, 4], [0, 4]], [[0, 0], [4, 0], [4, 4]]]


def test_a_robot_exactly_at_the_range_is_a_neighbour():
    p = [[1, 2], [3, 2]]
    for reach in (2.0, 2.5):
        cells = voronoi_cells(p, SQUARE, comm_range=reach)
        assert cell_moments(cells[0]).mass == 8.0  # split at x = 2
    alone = voronoi_cells(p, SQUARE, comm_range=1.999)
    assert cell_moments(alone[0]).mass == 16.0  # sees nobody: all of Q
    assert cell_moments(voronoi_cells(p, SQUARE, comm_range=0.5)[1]).mass == 16.0
    with pytest.raises(DimensionError, match="comm_range: expected a number > 0, got 0"):
        voronoi_cells(p, SQUARE, comm_range=0)
    with pytest.raises(DimensionError, match=r"positions: expected finite \(N, 2\)"):
        voronoi_cells([[1, 2, 3]], SQUARE)
    with pytest.raises(DimensionError, match="two robots at the same point"):
        voronoi_cells([[1, 1], [1, 1]], SQUARE)


def test_empty_and_degenerate_cells_have_zero_mass_and_nan_centroid():
    empty = cell_moments(np.zeros((0, 2)))
    assert (empty.mass, empty.error_estimate) == (0.0, 0.0)
    assert empty.moment.tolist() == [0.0, 0.0] and np.isnan(empty.centroid).all()
    assert empty.centroid.shape == (2,)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no 0/0 reaches the user
        flat = cell_moments([[0, 1], [1, 1], [2, 1]])
        flat_density = cell_moments([[0, 1], [1, 1], [2, 1]], lambda x, y: 1 + x)
    for m in (flat, flat_density):
        assert m.mass == 0.0 and np.isnan(m.centroid).all() and m.centroid.shape == (2,)
    assert flat.error_estimate == 0.0


def test_density_moments_are_accurate_with_an_honest_error_estimate():
    """A peaked Gaussian density on a small and a large square, against erf closed forms."""
    for side, width in ((0.5, 0.1), (1000.0, 150.0)):
        c = side / 2

        def phi(x, y, c=c, width=width):
            return np.exp(-((x - c) ** 2 + (y - c) ** 2) / width**2)

        one = width * np.sqrt(np.pi) * erf(c / width)  # int_0^side of exp(-(s - c)^2 / w^2)
        m = cell_moments([[0, 0], [side, 0], [side, side], [0, side]], phi)
        assert m.mass == pytest.approx(one**2, rel=1e-9)
        assert m.centroid == pytest.approx([c, c], rel=1e-9)
        assert 0 <= m.error_estimate <= 1e-10
    capped = cell_moments([[0, 0], [1, 0], [0, 1]], lambda x, y: np.exp(x), max_order=8)
    assert capped.error_estimate == np.inf  # no second order to compare with


def test_coverage_cost_with_a_density_against_dblquad():
    def phi(x, y):
        return np.exp(x) * np.cos(y)

    p = np.array([[0.3, 0.2], [1.2, 0.9]])
    cells = [np.zeros((0, 2)), np.array([[0, 0], [1.5, 0], [1.5, 1.2], [0, 1.2]])]
    expected, _ = dblquad(
        lambda y, x: 0.5 * ((x - 1.2) ** 2 + (y - 0.9) ** 2) * np.exp(x) * np.cos(y),
        0,
        1.5,
        0,
        1.2,
        epsabs=1e-13,
        epsrel=1e-13,
    )
    assert coverage_cost(p, cells, phi) == pytest.approx(expected, rel=1e-11)
    with pytest.raises(ValueError):
        coverage_cost(p[:1], cells)
