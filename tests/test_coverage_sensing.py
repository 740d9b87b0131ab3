"""Cells limited by a sensing disc: moments of V_i ∩ B(p_i, r_s) against an
independent geometry written here (vertical slices of the polygon and the disc, nested scipy
quad), closed forms, and the limited-range cost whose gradient the deployment follows."""

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.spatial import ConvexHull

from optcoord.apps.coverage import deploy_gradient
from optcoord.apps.coverage_geometry import ConvexPolygon, cell_moments, voronoi_cells
from optcoord.apps.coverage_sensing import sensed_cell_moments, sensed_coverage_cost


def slice_reference(poly, centre, radius, fn):
    """int over poly ∩ disc of fn(x, y) by vertical slices: y runs between the polygon's edges
    at x and the circle's two heights, x between the breakpoints (vertices, the circle's
    extremes, edge-circle crossings)."""
    cx, cy = centre
    x_lo, x_hi = max(poly[:, 0].min(), cx - radius), min(poly[:, 0].max(), cx + radius)
    points = [*poly[:, 0], cx - radius, cx + radius]
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        d = b - a  # |a + s d - c| = r: a quadratic in s
        qa, qb, qc = d @ d, 2 * d @ (a - centre), (a - centre) @ (a - centre) - radius**2
        disc = qb**2 - 4 * qa * qc
        if disc >= 0:
            for s in ((-qb - np.sqrt(disc)) / (2 * qa), (-qb + np.sqrt(disc)) / (2 * qa)):
                if 0 <= s <= 1:
                    points.append(a[0] + s * d[0])
    points = sorted(p for p in points if x_lo < p < x_hi)

    def heights(x):
        ys = []
        for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
            if min(a[0], b[0]) <= x <= max(a[0], b[0]) and a[0] != b[0]:
                ys.append(a[1] + (x - a[0]) * (b[1] - a[1]) / (b[0] - a[0]))
        half = np.sqrt(max(radius**2 - (x - cx) ** 2, 0.0))
        return max(min(ys), cy - half), min(max(ys), cy + half)

    def inner(x):
        lo, hi = heights(x)
        return quad(lambda y: fn(x, y), lo, hi, epsabs=1e-14, epsrel=1e-13)[0] if hi > lo else 0.0

    return quad(inner, x_lo, x_hi, points=points or None, limit=400, epsabs=1e-14, epsrel=1e-12)[0]


def random_cell(rng):
    hull = ConvexHull(rng.uniform(-1, 1, (12, 2)))
    return hull.points[hull.vertices]  # counter-clockwise


def gaussian(x, y):
    return np.exp(-((x - 0.3) ** 2 + (y + 0.2) ** 2))


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("density", [None, gaussian])
def test_sensed_moments_equal_the_slice_reference(seed, density):
    rng = np.random.default_rng(seed)
    poly = random_cell(rng)
    centre = poly.mean(axis=0) + rng.uniform(-0.1, 0.1, 2)
    radius = rng.uniform(0.2, 1.2)
    phi = (lambda x, y: 1.0) if density is None else (lambda x, y: float(gaussian(x, y)))
    mass = slice_reference(poly, centre, radius, phi)
    mx = slice_reference(poly, centre, radius, lambda x, y: x * phi(x, y))
    my = slice_reference(poly, centre, radius, lambda x, y: y * phi(x, y))
    got = sensed_cell_moments(poly, centre, radius, density)
    assert got.mass == pytest.approx(mass, rel=1e-9)
    np.testing.assert_allclose(got.moment, [mx, my], rtol=1e-9, atol=1e-12)
    assert got.error_estimate <= 1e-10


def test_closed_forms_disc_inside_and_polygon_inside():
    square = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    inside = sensed_cell_moments(square, [0.2, -0.1], 0.5)
    assert inside.mass == pytest.approx(np.pi * 0.25, rel=1e-12)
    np.testing.assert_allclose(inside.centroid, [0.2, -0.1], atol=1e-12)
    whole = sensed_cell_moments(square, [0.2, -0.1], 5.0)
    assert whole.mass == pytest.approx(4.0, rel=1e-12)
    np.testing.assert_allclose(whole.centroid, [0.0, 0.0], atol=1e-12)
    # a quarter disc: the disc centred on a corner
    corner = sensed_cell_moments(square, [1.0, 1.0], 1.0)
    assert corner.mass == pytest.approx(np.pi / 4, rel=1e-12)
    np.testing.assert_allclose(corner.centroid, [1 - 4 / (3 * np.pi)] * 2, rtol=1e-11)
    # a centre outside the polygon still integrates the intersection
    away = sensed_cell_moments(square, [2.0, 0.0], 1.5)
    assert away.mass == pytest.approx(
        slice_reference(square, np.array([2.0, 0.0]), 1.5, lambda x, y: 1.0), rel=1e-9
    )


def test_the_gradient_law_descends_the_limited_range_cost():
    """dJ_r/dp_i = -M_W (C_W - p_i) (Cortés, Martínez & Bullo 2005): central differences of
    J_r (cells recomputed) against the sensed moments."""
    region = ConvexPolygon([[0, 0], [2, 0], [2, 2], [0, 2]])
    p = np.array([[0.5, 0.6], [1.4, 0.5], [1.0, 1.5], [0.4, 1.6]])
    radius = 0.45

    def cost(points):
        return sensed_coverage_cost(points, voronoi_cells(points, region), radius, region, gaussian)

    cells = voronoi_cells(p, region)
    h = 1e-5
    for i in range(len(p)):
        m = sensed_cell_moments(cells[i], p[i], radius, gaussian)
        for k in range(2):
            step = np.zeros_like(p)
            step[i, k] = h
            numeric = (cost(p + step) - cost(p - step)) / (2 * h)
            assert numeric == pytest.approx(
                -m.mass * (m.centroid[k] - p[i, k]), rel=1e-6, abs=1e-10
            )


def test_deployment_with_a_sensing_radius_descends_and_reduces_to_the_unlimited_law():
    region = ConvexPolygon([[0, 0], [2, 0], [2, 2], [0, 2]])
    poses = np.array([[0.3, 0.3, 0.0], [0.5, 0.4, 1.0], [0.4, 0.6, -1.0], [0.6, 0.2, 0.5]])
    run = deploy_gradient(region, poses, sensing_range=0.4, comm_range=0.8, max_steps=100)
    assert np.all(np.diff(run.cost) <= 1e-12 * (1 + run.cost[0]))
    assert run.cost[-1] < run.cost[0]
    far = deploy_gradient(region, poses, sensing_range=10.0, max_steps=20)
    plain = deploy_gradient(region, poses, max_steps=20)
    np.testing.assert_allclose(far.points, plain.points, atol=1e-10)
    m = cell_moments(plain.cells[0])
    assert m.mass > 0
