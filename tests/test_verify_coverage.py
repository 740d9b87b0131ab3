"""verify.coverage, value by value: its cells (qhull), moments, and both verdicts' numbers,
keys and messages, against closed forms written here."""

import json

import numpy as np
import pytest

from verify.coverage import (
    cell_moments,
    check_centroidal,
    check_cost_nonincreasing,
    coverage_cells,
)
from verify.inputs import InvalidInput

SQUARE = [[0, 0], [4, 0], [4, 4], [0, 4]]
UNIT = [[0, 0], [1, 0], [1, 1], [0, 1]]


def rectangle_polar(x0, x1, y0, y1, p):
    """int over [x0, x1] x [y0, y1] of 1/2 |q - p|^2 dq, in closed form."""

    def line(lo, hi, c):  # int_lo^hi (s - c)^2 ds
        return ((hi - c) ** 3 - (lo - c) ** 3) / 3

    return 0.5 * ((y1 - y0) * line(x0, x1, p[0]) + (x1 - x0) * line(y0, y1, p[1]))


def square_polar(lo, hi, p):
    return rectangle_polar(lo, hi, lo, hi, p)


def test_cells_are_the_same_for_either_orientation_and_anywhere_in_the_plane():
    p = [[-3.0, -1.0], [-1.0, -1.0]]
    ccw = [[-4, -2], [0, -2], [0, 0], [-4, 0]]  # negative coordinates: the LP is unbounded
    for region in (ccw, ccw[::-1]):
        cells = coverage_cells(p, region)
        assert [cell_moments(c, q)[0] for c, q in zip(cells, p, strict=True)] == [4.0, 4.0]
        assert cells[0][:, 0].max() == pytest.approx(-2.0, abs=1e-12)
    triangle = coverage_cells([[1, 1]], [[0, 0], [3, 0], [0, 3]])  # three vertices suffice
    assert cell_moments(triangle[0], [1, 1])[0] == pytest.approx(4.5, rel=1e-12)


def test_an_empty_cell_is_zero_by_two_with_zero_mass_and_no_centroid():
    cells = coverage_cells([[0.5, 0.5], [10, 0.5]], UNIT)
    assert cells[1].shape == (0, 2)
    mass, centroid, polar = cell_moments(cells[1], [10, 0.5])
    assert (mass, polar) == (0.0, 0.0) and centroid.shape == (2,) and np.isnan(centroid).all()
    verdict = check_centroidal([[0.5, 0.5], [10, 0.5]], UNIT)  # it crashed on -inf margins
    assert not verdict.holds and verdict.counterexample["first_agent"] == 1
    assert verdict.counterexample["distance"] is None and verdict.margin is None
    json.dumps(verdict.to_dict(), allow_nan=False)  # a strict-JSON verdict
    assert verdict.no_margin == "robot 1 has an empty cell: no centroid to be at"
    assert verdict.message == "robot 1 has an empty cell: no centroid to be at"


def test_a_robot_exactly_at_the_range_is_a_neighbour():
    p = [[1, 2], [3, 2]]
    assert cell_moments(coverage_cells(p, SQUARE, comm_range=2.0)[0], p[0])[0] == 8.0
    assert cell_moments(coverage_cells(p, SQUARE, comm_range=1.99)[0], p[0])[0] == 16.0


def test_refused_inputs_name_what_was_expected():
    with pytest.raises(InvalidInput, match=r"region: expected >= 3 finite \(x, y\) vertices"):
        coverage_cells([[1, 1]], [[0, 0], [1, 0]])
    with pytest.raises(InvalidInput, match=r"points: expected finite \(N, 2\), got shape \(1, 3\)"):
        coverage_cells([[1, 1, 1]], SQUARE)
    with pytest.raises(InvalidInput, match="points: robots 0 and 1 are at the same place"):
        coverage_cells([[1, 1], [1, 1]], SQUARE)
    with pytest.raises(InvalidInput, match=r"points: expected \(2, N, 2\), got shape \(3, 1, 2\)"):
        check_cost_nonincreasing([0, 1], np.ones((3, 1, 2)), SQUARE)


def test_limited_range_costs_integrate_over_each_robots_own_view():
    """Two robots 3 apart with range 2 see nobody: each integrates over all of Q."""
    p = np.array([[[0.5, 2.0], [3.5, 2.0]]] * 2)
    alone = square_polar(0, 4, [0.5, 2.0]) + square_polar(0, 4, [3.5, 2.0])
    shared = rectangle_polar(0, 2, 0, 4, [0.5, 2.0]) + rectangle_polar(2, 4, 0, 4, [3.5, 2.0])
    limited = check_cost_nonincreasing([0, 1], p, SQUARE, comm_range=2.0, claimed=[alone] * 2)
    assert limited.holds, limited.message
    full = check_cost_nonincreasing([0, 1], p, SQUARE, claimed=[shared] * 2)
    assert full.holds, full.message
    assert not check_cost_nonincreasing([0, 1], p, SQUARE, claimed=[alone] * 2).holds
    cells = coverage_cells(p[0], SQUARE, comm_range=2.0)
    assert check_centroidal(p[0], SQUARE, comm_range=2.0).counterexample["centroid"] == [
        pytest.approx(2.0),
        pytest.approx(2.0),
    ]
    assert len(cells) == 2


def test_cost_verdict_numbers_keys_and_messages():
    t = [0.0, 1.0, 2.0]
    p = np.array([[[1.0, 1.0]], [[1.5, 1.5]], [[2.0, 2.0]]])  # towards the centre: J falls
    j = [square_polar(0, 4, q[0]) for q in p]
    v = check_cost_nonincreasing(t, p, SQUARE, rtol=1e-6)
    assert v.holds and v.condition == "coverage cost non-increasing"
    assert v.tolerance == pytest.approx(1e-6 * j[0], rel=1e-12)
    assert v.margin == pytest.approx(-max(j[1] - j[0], j[2] - j[1]), rel=1e-9)
    assert v.witness == {
        "samples": 3,
        "cost_initial": pytest.approx(j[0], rel=1e-12),
        "cost_final": pytest.approx(j[2], rel=1e-12),
    }
    assert v.message == f"the cost fell from {j[0]:.6g} to {j[2]:.6g} and never rose"
    back = check_cost_nonincreasing(t, p[[0, 2, 1]], SQUARE)
    assert not back.holds and back.margin == pytest.approx(-(j[1] - j[2]), rel=1e-9)
    assert back.counterexample == {"first_time": 2.0, "rise": pytest.approx(j[1] - j[2])}
    assert back.message == f"the cost rose by {j[1] - j[2]:.3g} at t = 2"
    still = check_cost_nonincreasing(t, np.array([p[0]] * 3), SQUARE, rtol=0.0)
    assert still.holds and still.margin == 0.0  # a rise of exactly zero is no rise


def test_a_claimed_cost_is_compared_relative_to_max_one_and_the_cost():
    t, p = [0.0, 1.0], np.array([[[0.2, 0.3]], [[0.5, 0.5]]])
    j = [square_polar(0, 1, q[0]) for q in p]  # costs below 1: the absolute floor applies
    assert check_cost_nonincreasing(t, p, UNIT, claimed=[j[0] + 0.5e-9, j[1]]).holds
    off = check_cost_nonincreasing(t, p, UNIT, claimed=[j[0], j[1] + 1.5e-9])
    assert not off.holds and off.margin == pytest.approx(-1.5e-9, rel=1e-3)
    assert off.counterexample == {
        "first_time": 1.0,
        "claimed": pytest.approx(j[1] + 1.5e-9, rel=1e-12),
        "actual": pytest.approx(j[1], rel=1e-12),
    }
    assert (
        off.message.startswith("the reported cost ") and "at t = 1 is not the cost" in off.message
    )
    short = check_cost_nonincreasing(t, p, UNIT, claimed=[j[0]])
    assert not short.holds and short.margin == -1.0 and short.counterexample["first_time"] == 0.0
    exact = [
        sum(cell_moments(c, q)[2] for c, q in zip(coverage_cells(x, UNIT), x, strict=True))
        for x in p
    ]
    assert check_cost_nonincreasing(t, p, UNIT, claimed=exact, rtol=0.0).holds


def test_centroidal_verdict_numbers_keys_and_messages():
    p = np.array([[1.0, 1.0], [3.0, 1.0], [1.0, 3.0], [3.0, 3.0]])  # the quadrants' centroids
    exact = check_centroidal(p, SQUARE, tolerance=0.0)
    assert exact.holds and exact.condition == "centroidal configuration"
    assert exact.witness == {"largest_distance": 0.0} and exact.counterexample is None
    assert exact.message == "largest distance to a centroid 0 (robot 0)"
    near = p + np.array([[0, 0], [0, 0], [0, 0], [5e-5, 0]])
    assert check_centroidal(near, SQUARE).holds  # default tolerance 1e-4
    far = p + np.array([[0, 0], [0, 0], [0, 0], [3e-4, 0]])
    v = check_centroidal(far, SQUARE)
    assert not v.holds and v.witness is None and v.tolerance == 1e-4
    assert v.counterexample["first_agent"] == 3
    assert v.counterexample["distance"] == pytest.approx(v.margin * -1 + 1e-4, rel=1e-9)
    assert v.message.endswith("(robot 3)")


def test_failing_verdicts_carry_condition_tolerance_and_margin():
    t = [0.0, 1.0, 2.0]
    p = np.array([[[1.0, 1.0]], [[2.0, 2.0]], [[1.0, 1.0]]])  # to the centre and back: J rises
    j = [square_polar(0, 4, q[0]) for q in p]
    rise = check_cost_nonincreasing(t, p, SQUARE, rtol=1e-6)
    assert (rise.condition, rise.holds) == ("coverage cost non-increasing", False)
    assert rise.tolerance == pytest.approx(1e-6 * j[0]) and rise.witness is None
    wrong = check_cost_nonincreasing(t, p, SQUARE, claimed=[2 * j[0], j[1], j[2]])
    assert (wrong.condition, wrong.holds) == ("coverage cost non-increasing", False)
    assert wrong.tolerance == pytest.approx(1e-9 * j[0]) and wrong.witness is None
    big = j[0] * (1 + 1.5e-9)  # relative to |J| when |J| > 1: off by 1.5e-9 J
    assert j[0] > 1 and not check_cost_nonincreasing(t[:1], p[:1], SQUARE, claimed=[big]).holds
    assert check_cost_nonincreasing(t[:1], p[:1], SQUARE, claimed=[j[0] * (1 + 0.5e-9)]).holds
    one = check_cost_nonincreasing(t[:1], p[:1], SQUARE)
    assert one.holds and one.margin == 0.0  # one sample: nothing could rise
    empty = check_centroidal([[0.5, 0.5], [10, 0.5]], UNIT, tolerance=1e-3)
    assert (empty.condition, empty.holds, empty.tolerance) == (
        "centroidal configuration",
        False,
        1e-3,
    )
    assert empty.counterexample == {"first_agent": 1, "distance": None, "centroid": None}


def test_orientation_is_decided_by_the_signed_area():
    """A clockwise region far from the origin (the mutated area formulas change sign there)."""
    cw = [[10, 10], [10, 14], [14, 14], [14, 10]]
    cells = coverage_cells([[11, 12], [13, 12]], cw)
    assert [cell_moments(c, q)[0] for c, q in zip(cells, [[11, 12], [13, 12]], strict=True)] == [
        pytest.approx(8.0),
        pytest.approx(8.0),
    ]
    thin = coverage_cells([[0.5, 0.25]], [[0, 0], [1, 0], [1, 0.5], [0, 0.5]])  # area 0.5 < 1
    assert cell_moments(thin[0], [0.5, 0.25])[0] == pytest.approx(0.5)
