"""verify.equality_lp: the checkers' LPs on HiGHS against scipy's linprog, and a problem grown
column by column against the same problem posed whole."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from verify.equality_lp import GrowingLP, solve_equality_lp


def hull_problem(rng, m, count):
    """Is the origin's w-line in the hull of ``count`` random points: min w over
    ``f lambda - w 1 = 0``, ``sum lambda = 1``, lambda >= 0 (the Filippov checker's LP)."""
    points = rng.normal(size=(m, count))
    a_eq = np.zeros((m + 1, count + 1))
    a_eq[:m, 0], a_eq[:m, 1:], a_eq[m, 1:] = -1.0, points, 1.0
    b_eq = np.r_[np.zeros(m), 1.0]
    cost = np.r_[1.0, np.zeros(count)]
    lower, upper = np.r_[-np.inf, np.zeros(count)], np.full(count + 1, np.inf)
    return cost, a_eq, b_eq, lower, upper


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 4), st.integers(2, 30))
def test_an_equality_lp_matches_scipy_linprog(seed, m, count):
    cost, a_eq, b_eq, lower, upper = hull_problem(np.random.default_rng(seed), m, count)
    got = solve_equality_lp(cost, a_eq, b_eq, lower, upper)
    reference = linprog(cost, A_eq=a_eq, b_eq=b_eq, bounds=list(zip(lower, upper, strict=True)),
                        method="highs")  # fmt: skip
    if reference.status == 2:  # infeasible: the line misses the hull
        assert got is None
        return
    assert reference.status == 0 and got is not None
    assert cost @ got.x == pytest.approx(reference.fun, abs=1e-9)
    np.testing.assert_allclose(got.duals, reference.eqlin.marginals, atol=1e-7)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 4))
def test_a_problem_grown_by_columns_solves_as_the_whole_problem(seed, m):
    rng = np.random.default_rng(seed)
    cost, a_eq, b_eq, lower, upper = hull_problem(rng, m, 24)
    grown = GrowingLP(b_eq)
    for first, last in ((0, 9), (9, 17), (17, 25)):  # w and 8 points, then 8 and 8 more
        part = slice(first, last)
        grown.add_columns(cost[part], lower[part], upper[part], a_eq[:, part])
        got = grown.solve()
        whole = solve_equality_lp(cost[:last], a_eq[:, :last], b_eq, lower[:last], upper[:last])
        assert (got is None) == (whole is None)
        if got is not None and whole is not None:
            assert got.x[0] == pytest.approx(whole.x[0], abs=1e-9)
    grown.set_cost(0, -1.0)  # the other end, from the last basis
    other = grown.solve()
    whole = solve_equality_lp(-cost, a_eq, b_eq, lower, upper)
    assert (other is None) == (whole is None)
    if other is not None and whole is not None:
        assert other.x[0] == pytest.approx(whole.x[0], abs=1e-9)


def test_the_solvers_are_quiet_and_at_the_stated_tolerance(capfd):
    from verify import equality_lp

    cost, a_eq, b_eq, lower, upper = hull_problem(np.random.default_rng(3), 2, 6)
    assert solve_equality_lp(cost, a_eq, b_eq, lower, upper) is not None
    grown = GrowingLP(b_eq)
    grown.add_columns(cost, lower, upper, a_eq)
    assert grown.solve() is not None
    for solver in (equality_lp._solver(), grown._solver):
        for name in ("primal_feasibility_tolerance", "dual_feasibility_tolerance"):
            assert solver.getOptionValue(name)[1] == equality_lp.TOLERANCE
        assert solver.getOptionValue("output_flag")[1] is False
    assert capfd.readouterr() == ("", "")  # nothing on the process's descriptors either


def test_arrays_of_the_wrong_length_are_refused_not_cut():
    cost, a_eq, b_eq, lower, upper = hull_problem(np.random.default_rng(4), 2, 5)
    for name, bad in (("cost", np.r_[cost, 0.0]), ("lower", lower[:-1]), ("upper", upper[:-1])):
        args = {"cost": cost, "lower": lower, "upper": upper, name: bad}
        with pytest.raises(ValueError, match=f"{name}: expected 6 values"):
            solve_equality_lp(args["cost"], a_eq, b_eq, args["lower"], args["upper"])
    with pytest.raises(ValueError, match="b_eq: expected 3 values"):
        solve_equality_lp(cost, a_eq, np.r_[b_eq, 0.0], lower, upper)
    with pytest.raises(ValueError, match="cost: expected 6 values"):
        GrowingLP(b_eq).add_columns(cost[:-1], lower, upper, a_eq)
