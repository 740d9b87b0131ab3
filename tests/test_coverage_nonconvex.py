"""Coverage in a non-convex region: optcoord's clipped cells (one vertex list, pieces joined by
zero-width edges, signed fans) against verify's ear-clipped triangles intersected by qhull."""

import numpy as np
import pytest

from optcoord.apps.coverage import deploy_gradient
from optcoord.apps.coverage_geometry import (
    ConvexPolygon,
    Polygon,
    cell_moments,
    coverage_cost,
    voronoi_cells,
)
from optcoord.errors import DimensionError
from verify.coverage import (
    cell_moments as checker_moments,
)
from verify.coverage import (
    check_centroidal,
    check_cost_nonincreasing,
    coverage_cell_pieces,
    coverage_cells,
    triangulate,
)
from verify.inputs import InvalidInput

L_SHAPE = [[0, 0], [4, 0], [4, 1.5], [1.5, 1.5], [1.5, 4], [0, 4]]  # area 16 - 2.5^2 = 9.75
U_SHAPE = [[0, 0], [5, 0], [5, 4], [3.5, 4], [3.5, 1.2], [1.5, 1.2], [1.5, 4], [0, 4]]


def _reference_moments(pieces, point):
    parts = [checker_moments(c, point) for c in pieces]
    mass = sum(m for m, _, _ in parts)
    return mass, sum(m * c for m, c, _ in parts) / mass, sum(j for _, _, j in parts)


@pytest.mark.parametrize("shape", [L_SHAPE, U_SHAPE])
@pytest.mark.parametrize("seed", range(6))
def test_clipped_cells_agree_with_the_checkers_triangles(shape, seed):
    region = Polygon(shape)
    rng = np.random.default_rng(seed)
    lo, hi = np.min(shape, axis=0), np.max(shape, axis=0)
    points = rng.uniform(lo, hi, (7, 2))
    comm = [np.inf, 2.0][seed % 2]
    cells = voronoi_cells(points, region, comm_range=comm)
    pieces = coverage_cell_pieces(points, shape, comm_range=comm)
    for cell, parts, p in zip(cells, pieces, points, strict=True):
        mine = cell_moments(cell)
        if not parts:
            assert mine.mass == pytest.approx(0.0, abs=1e-12)
            continue
        mass, centroid, _ = _reference_moments(parts, p)
        assert mine.mass == pytest.approx(mass, rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(mine.centroid, centroid, rtol=0, atol=1e-11)
    pairs = zip(pieces, points, strict=True)
    reference_cost = sum(_reference_moments(c, p)[2] for c, p in pairs if c)
    assert coverage_cost(points, cells) == pytest.approx(reference_cost, rel=1e-12)
    if comm == np.inf:  # the true cells partition Q
        assert sum(cell_moments(c).mass for c in cells) == pytest.approx(region.area, rel=1e-12)


def test_a_cell_in_two_pieces_has_the_moments_of_both():
    """Robot 0 near the U's left arm and far from the right one, robot 1 in the bottom middle:
    robot 0's cell is cut into two parts by the notch... closed form by hand."""
    region = Polygon([[0, 0], [4, 0], [4, 2], [3, 2], [3, 1], [1, 1], [1, 2], [0, 2]])
    points = np.array([[2.0, 1.5], [2.0, 0.25]])  # bisector y = 0.875 (inside the notch's base)
    cells = voronoi_cells(points, region)
    top = cell_moments(cells[0])
    # above y = 0.875: the strip 0.875..1 over x in [0, 4], and the two arms [0,1] and [3,4]
    # from 1 to 2
    strip, arm = 4 * 0.125, 1.0
    assert top.mass == pytest.approx(strip + 2 * arm, rel=1e-14)
    y = (strip * 0.9375 + 2 * arm * 1.5) / (strip + 2 * arm)
    np.testing.assert_allclose(top.centroid, [2.0, y], atol=1e-14)
    smooth = cell_moments(cells[0], lambda x, y: 1.0 + 0.0 * x)  # the signed fan, quadrature
    assert smooth.mass == pytest.approx(top.mass, rel=1e-12)


def test_a_density_over_a_non_convex_cell_matches_its_convex_pieces():
    region = Polygon(U_SHAPE)
    points = np.array([[2.5, 3.0], [2.5, 0.5], [0.7, 0.6]])

    def density(x, y):
        return np.exp(-((x - 1.0) ** 2 + (y - 3.0) ** 2))

    cells = voronoi_cells(points, region)
    pieces = coverage_cell_pieces(points, U_SHAPE)
    for cell, parts in zip(cells, pieces, strict=True):
        mine = cell_moments(cell, density)
        by_parts = [cell_moments(c, density) for c in parts]
        mass = sum(m.mass for m in by_parts)
        assert mine.mass == pytest.approx(mass, rel=1e-9)
        moment = sum(m.moment for m in by_parts)
        np.testing.assert_allclose(mine.moment, moment, rtol=1e-9)


def test_polygon_checks_and_containment():
    with pytest.raises(DimensionError, match="simple polygon"):
        Polygon([[0, 0], [2, 2], [2, 0], [0, 2]])  # a bow tie
    with pytest.raises(DimensionError, match="simple polygon"):
        Polygon([[0, 0], [4, 0], [4, 4], [2, 0.0], [0, 4]])  # touches the bottom edge
    with pytest.raises(DimensionError, match="convex"):
        ConvexPolygon(L_SHAPE)
    region = Polygon(L_SHAPE)
    assert not region.convex and region.area == pytest.approx(9.75, rel=1e-15)
    assert Polygon(L_SHAPE[::-1]).vertices.tolist() == region.vertices.tolist()
    points = np.random.default_rng(0).uniform(-0.5, 4.5, (400, 2))
    inside = ((points >= 0) & (points <= 4)).all(axis=1) & (
        (points[:, 0] <= 1.5) | (points[:, 1] <= 1.5)
    )
    np.testing.assert_array_equal(region.contains(points), inside)
    assert region.contains([[1.5, 3.0], [4.0, 0.5], [2.0, 1.5]]).all()  # on the boundary


def test_triangulate_covers_the_region_once():
    for shape in (L_SHAPE, U_SHAPE):
        triangles = triangulate(shape)
        assert len(triangles) == len(shape) - 2
        area = sum(checker_moments(t, [0, 0])[0] for t in triangles)
        assert area == pytest.approx(Polygon(shape).area, rel=1e-14)
        assert all(checker_moments(t, [0, 0])[0] > 0 for t in triangles)
    with pytest.raises(InvalidInput, match="not convex"):
        coverage_cells([[1, 1], [3, 1]], L_SHAPE)


def test_deployment_in_an_l_shape_lowers_the_cost_and_ends_centroidal():
    region = Polygon(L_SHAPE)
    rng = np.random.default_rng(3)
    start = np.column_stack([rng.uniform(0.2, 1.3, 5), rng.uniform(0.2, 1.3, 5), np.zeros(5)])
    run = deploy_gradient(region, start, gain=2.0, sample_time=0.1, max_steps=600, epsilon=1e-10)
    assert run.status == "converged", run.message
    verdict = check_cost_nonincreasing(run.t, run.points, L_SHAPE, claimed=run.cost)
    assert verdict.holds, verdict.message
    final = check_centroidal(run.points[-1], L_SHAPE, tolerance=1e-3)
    assert final.holds, final.message
    with pytest.raises(DimensionError, match="convex region"):
        deploy_gradient(region, start, sensing_range=1.0)
