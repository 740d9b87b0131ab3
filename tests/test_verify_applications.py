"""The checkers of formations, of the Robotarium simulator's report and of coverage with a
density or a non-convex region, against closed forms."""

import math

import numpy as np
import pytest

from verify.coverage import cell_moments, coverage_cost, triangulate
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


SQUARE = [[0, 0], [1, 0], [1, 1], [0, 1]]


def test_the_verdicts_read_as_documented():
    """Names, messages, witnesses and counterexamples are what the user reads: pinned."""
    near = check_shape([[5, 5], [6, 5], [6.3, 6], [5, 6]], SQUARE, 0.0, tolerance=0.3)
    assert (near.condition, near.holds, near.message) == (
        "formation shape",
        True,
        "largest deviation from the shape 0.225 (tolerance 0.3)",
    )
    assert near.witness == {"shape_error": pytest.approx(0.225)} and near.counterexample is None
    exact = check_shape([[5, 5], [6, 5], [6, 6], [5, 6]], SQUARE, 0.0, tolerance=0.0 + 1e-300)
    assert exact.holds  # an error equal to the tolerance holds (0 <= 1e-300)
    at = check_shape([[0, 0], [1, 0], [1, 1], [0, 1]], SQUARE, 0.0, tolerance=1e-9, anchored=True)
    off = check_shape([[2, 0], [3, 0], [3, 1], [2, 1]], SQUARE, 0.0, tolerance=1e-9, anchored=True)
    assert at.holds and not off.holds and off.counterexample == {"shape_error": 2.0}
    apart = check_separation([0.0, 1.0], [[[1, 1], [2, 1]], [[1, 1], [1.5, 1]]], distance=0.11)
    assert apart.to_dict() == {
        "condition": "robots kept apart",
        "holds": True,
        "margin": pytest.approx(0.39),
        "no_margin": None,
        "tolerance": 0.11,
        "witness": {"time": 1.0, "robots": [0, 1], "distance": 0.5},
        "counterexample": None,
        "message": "closest approach 0.5 (robots 0 and 1 at t = 1); above 0.11",
    }
    pair = check_separation([0.0], [[[3, 4], [0, 0]]], distance=4.9)  # two robots: one pair
    assert pair.holds and pair.witness["distance"] == 5.0
    close = check_separation([0.0], [[[3, 4], [0, 0]]], distance=5.0)
    assert close.message == "closest approach 5 (robots 0 and 1 at t = 0); not above 5"
    one = check_separation([0.0], [[[1, 1]]], distance=0.11)
    assert (one.holds, one.margin, one.message, one.no_margin, one.witness) == (
        True,
        None,
        "one robot: no pair to keep apart",
        "one robot: no pair to keep apart",
        {"robots": 1},
    )
    far = check_close_to("end", 1.05, 1.0, rtol=0.02)
    assert far.to_dict() == {
        "condition": "end",
        "holds": False,
        "margin": pytest.approx(-0.03),
        "no_margin": None,
        "tolerance": 0.02,
        "witness": None,
        "counterexample": {"value": 1.05, "reference": 1.0, "difference": pytest.approx(0.05)},
        "message": "1.05 against 1: off by 0.05 (beyond 0.02)",
    }
    assert check_close_to("end", 1.01, 1.0, rtol=0.02).message == (
        "1.01 against 1: off by 0.01 (within 0.02)"
    )
    assert check_close_to("end", 1.0, 1.0, atol=1e-12).holds  # no difference, any tolerance
    report = check_testbed_report("Your simulation will take approximately 3 real seconds when")
    assert report.to_dict() == {
        "condition": "testbed limits",
        "holds": True,
        "margin": 0.0,
        "no_margin": None,
        "tolerance": 0.0,
        "witness": {"seconds": 3, "actuator": 0, "collision": 0, "boundary": 0},
        "counterexample": None,
        "message": "no actuator, collision or boundary errors; about 3 s on the testbed",
    }
    bad = check_testbed_report(
        "take approximately 3 real seconds\nSimulation had 2 iteration(s) where robots collided."
    )
    assert (bad.margin, bad.message) == (
        -2.0,
        "the simulator counted iterations with errors: 2 collision",
    )
    with pytest.raises(InvalidInput, match=r"no report \(no call_at_scripts_end\?\)"):
        read_testbed_report("")


def test_the_checkers_refuse_what_they_cannot_read():
    with pytest.raises(InvalidInput, match=r"expected two \(N, 2\), got \(1, 2, 2\), \(2, 2\)"):
        shape_error([[[0, 0], [1, 1]]], [[0, 0], [1, 1]], 0.0)
    with pytest.raises(InvalidInput, match="points, offsets and heading must be finite"):
        shape_error([[0, 0], [1, 1]], [[0, 0], [1, 1]], math.inf)
    with pytest.raises(InvalidInput, match=r"positions: expected finite \(2, N, 2\)"):
        check_separation([0.0, 1.0], [[[0, 0, 0]], [[0, 0, 0]]], distance=0.1)
    with pytest.raises(InvalidInput, match="density"):
        density_function("__import__('os')")
    with pytest.raises(InvalidInput, match="robots 0 and 2 are at the same place"):
        coverage_cost([[0.5, 0.5], [1.5, 0.5], [0.5, 0.5]], L_SQUARES)


def test_density_moments_of_an_asymmetric_and_of_a_zero_density():
    """phi = x on the unit triangle: M = 1/6, int x^2 = 1/12, int x y = 1/24."""
    mass, centroid, _ = density_moments(TRIANGLE, [0, 0], density_function("x"))
    assert mass == pytest.approx(1 / 6, rel=1e-13)
    np.testing.assert_allclose(centroid, [0.5, 0.25], rtol=1e-13)
    mass, centroid, cost = density_moments(TRIANGLE, [0, 0], density_function("0"))
    assert mass == 0.0 and cost == 0.0 and np.isnan(centroid).all() and centroid.shape == (2,)
    mass, centroid, cost = density_moments([[0, 0], [1, 0]], [0, 0], density_function("1"))
    assert cost == 0.0 and centroid.shape == (2,)


def test_a_robot_with_an_empty_cell_adds_nothing_to_the_cost():
    centres = [[0.5, 0.5], [1.5, 0.5], [0.5, 1.5]]
    far = [*centres, [1.8, 1.8]]  # in the L's missing square, nearer to no point of the L
    assert coverage_cost(far, L_SQUARES) == pytest.approx(3 / 12, rel=1e-12)


def test_convex_regions_are_one_piece_and_non_convex_ones_are_refused_as_cells():
    from verify.coverage import coverage_cells

    pentagon = [[0, 0], [4, 0], [5, 2.5], [2, 4.5], [-0.5, 2.5]]
    cells = coverage_cells([[1, 1], [3, 1]], pentagon)
    assert len(cells) == 2 and all(len(c) >= 3 for c in cells)
    for region in (L_SQUARES, [[0, 0], [4, 0], [4, 4], [2, 1], [0, 4]]):
        with pytest.raises(InvalidInput, match="not convex"):
            coverage_cells([[1, 1], [3, 1]], region)


def test_random_star_polygons_are_tiled_once_by_their_triangles():
    """Each of 2,000 random points of a star-shaped polygon lies in exactly one triangle (and
    none outside it)."""
    rng = np.random.default_rng(11)
    for _ in range(10):
        k = int(rng.integers(5, 14))
        angles = np.sort(rng.uniform(0, 2 * np.pi, k))
        radius = rng.uniform(0.3, 1.0, k)
        centre = np.array([3.0, -2.0])
        polygon = np.column_stack([radius * np.cos(angles), radius * np.sin(angles)]) + centre
        triangles = triangulate(polygon)
        points = rng.uniform(polygon.min(axis=0), polygon.max(axis=0), (2000, 2))
        counts = np.zeros(len(points), dtype=int)
        for a, b, c in triangles:
            d = [
                (q[0] - o[0]) * (points[:, 1] - o[1]) - (q[1] - o[1]) * (points[:, 0] - o[0])
                for o, q in ((a, b), (b, c), (c, a))
            ]
            counts += (d[0] > 0) & (d[1] > 0) & (d[2] > 0)
        inside = _crossing_number(points, polygon)
        assert np.all(counts[inside] == 1) and np.all(counts[~inside] == 0)


def _crossing_number(points, polygon):
    v, w = polygon, np.roll(polygon, -1, axis=0)
    x, y = points[:, None, 0], points[:, None, 1]
    straddles = (v[None, :, 1] > y) != (w[None, :, 1] > y)
    at = v[None, :, 0] + (y - v[None, :, 1]) * (w[None, :, 0] - v[None, :, 0]) / (
        w[None, :, 1] - v[None, :, 1] + 1e-300
    )
    return (np.sum(straddles & (x < at), axis=1) % 2) == 1


def test_corner_lists_are_ordered_counter_clockwise_and_flat_ones_dropped():
    from verify.coverage import _ordered

    corners = np.array([[2.0, -2.0], [1.0, -3.0], [1.0, -2.0], [2.0, -3.0]])  # a unit square
    ordered = _ordered(corners)
    x, y = ordered[:, 0], ordered[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(1.0)
    assert _ordered(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])).shape == (0, 2)
    assert _ordered(np.array([[0.0, 0.0], [1.0, 1.0]])).shape == (0, 2)


def test_the_checkers_errors_read_as_documented():
    import re

    cases = [
        (
            lambda: triangulate([[0, 0], [2, 2], [2, 0], [0, 2]]),
            "region: its triangles overlap; the polygon is not simple",
        ),
        (
            lambda: shape_error([[0, 0, 0], [1, 1, 1]], [[0, 0, 0], [1, 1, 1]], 0.0),
            "points and offsets: expected two (N, 2), got (2, 3), (2, 3)",
        ),
        (
            lambda: shape_error([[0, 0]], [[0, 0]], math.nan),
            "points, offsets and heading must be finite",
        ),
        (lambda: check_close_to("x", 1.0, 2.0), "atol or rtol: expected a tolerance > 0"),
        (
            lambda: read_testbed_report("x"),
            "the simulator's output has no report (no call_at_scripts_end?)",
        ),
        (
            lambda: density_moments(TRIANGLE, [0, 0], density_function("-1")),
            "density: expected finite values >= 0 over the region",
        ),
    ]
    for call, message in cases:
        with pytest.raises(InvalidInput, match=f"^{re.escape(message)}$"):
            call()
    flat = [[0, 0], [1, 0], [2, 0], [3, 0]]  # every corner flat: no ear anywhere
    with pytest.raises(InvalidInput, match=r"^region: no ear to cut; the polygon is not simple$"):
        triangulate(flat)
    with pytest.raises(InvalidInput, match=r"^density: "):
        density_function("y ** ")


def test_the_tolerances_are_inclusive_and_relative_to_the_reference():
    # one robot of four off by exactly 1: deviations 0.75 and 0.25 (exact in binary)
    moved = [[1, 0], [1, 0], [1, 1], [0, 1]]
    assert shape_error(moved, SQUARE, 0.0) == 0.75
    assert check_shape(moved, SQUARE, 0.0, tolerance=0.75).holds
    assert not check_shape(moved, SQUARE, 0.0, tolerance=0.7499999).holds
    at = check_close_to("x", 1.5, 1.0, atol=0.5)
    assert at.holds and at.witness == {"value": 1.5, "reference": 1.0, "difference": 0.5}
    assert at.counterexample is None
    relative = check_close_to("x", 10.5, 10.0, rtol=0.06)  # 0.5 <= 0.06 x 10
    assert relative.holds and relative.tolerance == pytest.approx(0.6)
    assert not check_close_to("x", 10.5, 10.0, rtol=0.04).holds
    two = check_testbed_report(
        "take approximately 3 real seconds\n"
        "Simulation had 2 iteration(s) where robots collided.\n"
        "Simulation had 7 iteration(s) where the actuator limits were exceeded."
    )
    assert (
        two.message == ("the simulator counted iterations with errors: 7 actuator, 2 collision")
        and two.margin == -9.0
    )
    one = check_separation([0.0], [[[1, 1]]], distance=0.11)
    assert (one.condition, one.tolerance) == ("robots kept apart", 0.11)


def test_a_convex_region_with_a_straight_vertex_is_one_piece():
    from verify.coverage import coverage_cells

    square = [[0, 0], [1, 0], [2, 0], [2, 2], [0, 2]]  # (1, 0) is on a straight edge
    cells = coverage_cells([[0.5, 1], [1.5, 1]], square)
    assert [round(float(cell_moments(c, [0, 0])[0]), 12) for c in cells] == [2.0, 2.0]


def test_a_region_beyond_1e150_is_refused_and_one_at_1e150_is_read():
    """Areas multiply two coordinates: at 1.3e154 they overflow, so the checker refuses the
    region by name; at 1e150 exactly a square is still triangulated to its area."""
    whole = r"^region: coordinates within \+-1e150 \(their products must not overflow\)$"
    with pytest.raises(InvalidInput, match=whole):
        triangulate([[0, 0], [1.3e154, 0], [1.3e154, 1], [0, 1]])
    with pytest.raises(InvalidInput, match=r"within \+-1e150"):
        triangulate([[0, 0], [1, 0], [1, 1], [0, -1.0000001e150]])
    side = 1e150
    tris = triangulate([[0, 0], [side, 0], [side, side], [0, side]])

    def twice_area(t):
        (ax, ay), (bx, by) = t[1] - t[0], t[2] - t[0]
        return abs(ax * by - ay * bx)

    area = sum(0.5 * twice_area(t) for t in tris)
    assert area == pytest.approx(side * side, rel=1e-14)


def test_a_region_is_read_as_floats_and_refused_unless_it_is_n_by_2():
    """Integer vertices are read as floats: 4e9 squared overflows int64, not float64."""
    side = 4_000_000_000
    tris = triangulate([[0, 0], [side, 0], [side, side], [0, side]])
    (ax, ay), (bx, by) = tris[0][1] - tris[0][0], tris[0][2] - tris[0][0]
    assert abs(ax * by - ay * bx) == pytest.approx(float(side) ** 2, rel=1e-15)
    for bad in ([0.0, 1.0, 2.0, 3.0], np.zeros((4, 3)), [[0, 0], [1, 0]]):
        with pytest.raises(InvalidInput, match=r"region: expected >= 3 finite \(x, y\) vertices"):
            triangulate(bad)
