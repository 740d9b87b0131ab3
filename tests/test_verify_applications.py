"""The checkers of formations, of the Robotarium simulator's report and of coverage with a
density or a non-convex region, against closed forms."""

import math

import numpy as np
import pytest

from verify.coverage import coverage_cost, triangulate
from verify.coverage_density import density_function, density_moments
from verify.formation import check_separation, check_shape, shape_error
from verify.inputs import InvalidInput
from verify.testbed import check_close_to, check_testbed_report, read_testbed_report

TRIANGLE = [[0, 0], [1, 0], [0, 1]]
L_SQUARES = [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]


def test_the_shape_error_is_the_shape_up_to_a_translation_in_the_frame():
    rng = np.random.default_rng(0)
    offsets = rng.normal(size=(5, 2))
    heading = 0.7
    c, s = math.cos(heading), math.sin(heading)
    placed = offsets @ np.array([[c, s], [-s, c]]) + [3.0, -2.0]
    assert shape_error(placed, offsets, heading) == pytest.approx(0.0, abs=1e-14)
    assert shape_error(placed, offsets, heading + 0.1) > 0.01  # the frame is not ignored
    moved = placed.copy()
    moved[2] += [0.4, 0.0]  # one robot off by 0.4: residuals 0.32 for it, 0.08 for the rest
    assert shape_error(moved, offsets, heading) == pytest.approx(0.32, abs=1e-12)
    anchored = shape_error(placed - [3.0, -2.0], offsets, heading, anchored=True)
    assert anchored == pytest.approx(0.0, abs=1e-14)
    assert shape_error(placed, offsets, heading, anchored=True) == pytest.approx(math.hypot(3, 2))
    v = check_shape(placed, offsets, heading, tolerance=1e-9)
    assert v.holds and v.witness["shape_error"] < 1e-13 and v.margin > 0
    for bad in ([[0, 0]], [[math.nan, 0]] * 5):
        with pytest.raises(InvalidInput):
            shape_error(bad, offsets, heading)
    with pytest.raises(InvalidInput, match="tolerance"):
        check_shape(placed, offsets, heading, tolerance=0.0)


def test_separation_finds_the_closest_approach_over_time():
    t = np.linspace(0, 1, 11)
    p = np.zeros((11, 3, 2))
    p[:, 1, 0] = 1.0 - 0.5 * t  # robot 1 approaches robot 0 to 0.5 at t = 1
    p[:, 2] = [0.0, 2.0]
    v = check_separation(t, p, distance=0.11)
    assert v.holds and v.witness == {"time": 1.0, "robots": [0, 1], "distance": 0.5}
    assert v.margin == pytest.approx(0.39)
    assert check_separation(t, p, distance=0.5).holds is False  # at the distance: not above
    assert check_separation(t[:1], p[:1, :1], distance=0.11).margin is None
    with pytest.raises(InvalidInput):
        check_separation(t, p[:5], distance=0.11)


def test_the_simulators_report_and_closeness():
    quiet = "Your simulation will take approximately 31 real seconds when deployed"
    v = check_testbed_report(quiet + "\nNo errors in your simulation!")
    assert v.holds and v.witness["seconds"] == 31
    with pytest.raises(InvalidInput, match="no report"):
        read_testbed_report("Traceback (most recent call last):")
    close = check_close_to("x", 1.0 + 1e-3, 1.0, atol=1e-3, rtol=1e-3)
    assert close.holds and close.margin == pytest.approx(1e-3, abs=1e-12)
    with pytest.raises(InvalidInput):
        check_close_to("x", 1.0, 1.0)


def test_density_moments_of_a_polynomial_density_are_exact():
    """phi = x y on the unit triangle: M = 1/24, int x^2 y = 1/60 (centroid 2/5 both ways),
    int 1/2 |q|^2 x y = 1/120 (Beta integrals)."""
    mass, centroid, cost = density_moments(TRIANGLE, [0, 0], density_function("x*y"))
    assert mass == pytest.approx(1 / 24, rel=1e-13)
    np.testing.assert_allclose(centroid, [0.4, 0.4], rtol=1e-13)
    assert cost == pytest.approx(1 / 120, rel=1e-13)
    # about another point: int 1/2 |q - p|^2 = int 1/2 |q|^2 - p . int q + 1/2 |p|^2 M
    p = np.array([0.3, -0.2])
    _, _, shifted = density_moments(TRIANGLE, p, density_function("x*y"))
    first = mass * centroid
    assert shifted == pytest.approx(cost - p @ first + 0.5 * (p @ p) * mass, rel=1e-12)


def test_density_moments_refuse_what_they_cannot_integrate():
    with pytest.raises(InvalidInput, match=">= 0"):
        density_moments(TRIANGLE, [0, 0], density_function("x - 0.5"))
    with pytest.raises(InvalidInput, match="not resolved"):
        density_moments(TRIANGLE, [0, 0], density_function("sqrt(abs(x - 0.31))"))
    mass, centroid, _ = density_moments([[0, 0], [1, 0]], [0, 0], density_function("1"))
    assert mass == 0.0 and np.isnan(centroid).all()


def test_the_coverage_cost_of_an_l_at_its_squares_centres():
    centres = [[0.5, 0.5], [1.5, 0.5], [0.5, 1.5]]
    assert coverage_cost(centres, L_SQUARES) == pytest.approx(3 / 12, rel=1e-14)
    assert coverage_cost(centres, L_SQUARES, density="2") == pytest.approx(6 / 12, rel=1e-12)
    # within 1.0 of each other the robots see their neighbours: the same cells
    assert coverage_cost(centres, L_SQUARES, comm_range=1.0) == pytest.approx(3 / 12, rel=1e-14)
    # with no neighbour in range every robot's cell is the whole L:
    # int 1/2 |q - c|^2 over the L = sum over its squares of 1/12 + 1/2 |centre - c|^2
    alone = coverage_cost(centres, L_SQUARES, comm_range=0.5)
    d2 = [[0, 1, 1], [1, 0, 2], [1, 2, 0]]
    assert alone == pytest.approx(sum(3 / 12 + 0.5 * sum(r) for r in d2), rel=1e-12)


def test_ear_clipping_cuts_a_polygon_into_v_minus_2_triangles():
    comb = [
        [0, 0],
        [5, 0],
        [5, 2],
        [4, 2],
        [4, 1],
        [3, 1],
        [3, 2],
        [2, 2],
        [2, 1],
        [1, 1],
        [1, 2],
        [0, 2],
    ]
    triangles = triangulate(comb)
    assert len(triangles) == len(comb) - 2

    def area(t):
        (ax, ay), (bx, by), (cx, cy) = t[1] - t[0], t[2] - t[0], [0, 0]
        return 0.5 * (ax * by - ay * bx) + cx + cy

    assert all(area(t) > 0 for t in triangles)  # counter-clockwise, none flat
    assert sum(area(t) for t in triangles) == pytest.approx(8.0, rel=1e-14)  # 5 x 2 less 2
    with pytest.raises(InvalidInput, match="not simple"):
        triangulate([[0, 0], [2, 2], [2, 0], [0, 2]])  # a bow tie
    with pytest.raises(InvalidInput, match="not simple"):
        triangulate([[0, 0], [3, 0], [3, 3], [1, -1], [0, 3]])  # an edge through another
