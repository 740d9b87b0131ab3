"""Exact values and boundaries of the checkers, so that a changed formula fails a test."""

import numpy as np
import pytest

from verify.inputs import InvalidInput

# --- Theorem 4's conditions -------------------------------------------------------------------


def test_theorem4_margin_is_the_smallest_eigenvalue_of_l_plus_b():
    from verify.lyapunov import check_theorem4_conditions

    path = np.array([[1, 1, 0], [1, 1, 1], [0, 1, 1]])  # undirected path 0 - 1 - 2
    v = check_theorem4_conditions(path, [1.0, 0.0, 0.0])
    lap = np.diag(path.sum(axis=1)) - path
    expected = np.linalg.eigvalsh(lap + np.diag([1.0, 0.0, 0.0])).min()
    assert v.holds and v.margin == pytest.approx(expected, rel=1e-12)
    assert v.witness["smallest_eigenvalue"] == pytest.approx(expected, rel=1e-12)


def test_theorem4_names_each_structural_problem():
    from verify.lyapunov import check_theorem4_conditions

    apart = check_theorem4_conditions([[1, 0], [0, 1]], [1.0, 1.0])
    assert apart.counterexample["problems"] == ["S is not connected"]
    unpinned = check_theorem4_conditions([[1, 1], [1, 1]], [0.0, 0.0])
    assert unpinned.counterexample["problems"] == [
        "no agent sees the leader (B = 0)",
        "L + B is not positive definite",
    ]
    # a structural failure has no margin; the eigenvalue 0 of L is still reported
    assert unpinned.margin is None
    assert unpinned.counterexample["smallest_eigenvalue"] == pytest.approx(0.0, abs=1e-12)
    # one-way links still connect the graph: only the direction is a problem
    directed = check_theorem4_conditions([[1, 0, 0], [1, 1, 0], [0, 1, 1]], [1.0, 0.0, 0.0])
    assert len(directed.counterexample["problems"]) == 1
    assert "directed" in directed.counterexample["problems"][0] and directed.margin is None


# --- extremes and non-increasing values: the stated tolerances ---------------------------------


@pytest.mark.parametrize(("rise", "holds"), [(0.9e-9, True), (1.1e-9, False)])
def test_extremes_tolerance_is_1e_9_of_one_plus_the_largest_state(rise, holds):
    from verify.lyapunov import check_extremes_monotone

    scale = 1.0 + 10.0  # max |x| = 10
    x = [[0.0, 10.0], [0.0, 10.0 + rise * scale]]
    v = check_extremes_monotone([0.0, 1.0], x)
    assert v.holds is holds and v.tolerance == pytest.approx(1e-9 * scale)
    assert v.condition == "extremes monotone (proof point (a))"
    assert check_extremes_monotone([0.0, 1.0], x, tolerance=1.0).holds  # an explicit one is used


def test_extremes_over_the_delay_window():
    from verify.lyapunov import check_extremes_monotone

    # the maximum dips and comes back within the window r = 1: monotone over the window only
    t = [0.0, 0.5, 1.0]
    x = [[0.0, 1.0], [0.0, 0.8], [0.0, 1.0]]
    assert not check_extremes_monotone(t, x).holds
    windowed = check_extremes_monotone(t, x, delay_bound=1.0)
    assert windowed.holds and windowed.witness["delay_bound"] == 1.0
    assert "r = 1" in windowed.condition


@pytest.mark.parametrize(("rise", "holds"), [(0.9e-6, True), (1.1e-6, False)])
def test_nonincreasing_tolerance_is_relative_to_the_first_value(rise, holds):
    from verify.lyapunov import check_nonincreasing

    v = check_nonincreasing([0.0, 1.0, 2.0], [9.0, 8.0, 8.0 + rise])  # rtol 1e-7 x (1 + 9)
    assert v.holds is holds and v.tolerance == pytest.approx(1e-6)
    assert v.condition == "V non-increasing"


# --- the run checker reads delayed signals the right way ---------------------------------------


def test_delayed_values_come_from_the_past_and_the_history_is_x_at_t0():
    from verify.run_consistency import check_run_consistency

    # agent 0 climbs towards agent 2 (at 5); agent 1, at 0.5, hears agent 0 one second late:
    # what it sees is x_0 before t0, i.e. x_0(t0) = 0, below it, so it moves down
    alpha = np.zeros((1, 3, 3))
    alpha[0, 0, 2] = alpha[0, 1, 0] = 1.0
    delay = np.zeros((3, 3))
    delay[1, 0] = 1.0
    t = [0.0, 0.25, 0.5]
    x = [[0.0, 0.5, 5.0], [0.25, 0.25, 5.0], [0.5, 0.0, 5.0]]
    v = check_run_consistency(t, x, [0.0], alpha, schedule=[0.0], initial=x[0], delay=delay)
    assert v.holds, v.message
    # without the delay agent 1 would see agent 0 below until they meet, then above
    undelayed = check_run_consistency(t, x, [0.0], alpha, schedule=[0.0], initial=x[0])
    assert not undelayed.holds and undelayed.counterexample["first_agent"] == 1


# --- plain data the checkers refuse ----------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (([[0, 0, 0], [1, 0, 0]], [0, 0], [True, False], 0.2), "alpha"),
        (([[0, 0], [1, 0]], [0, 0], [True, False, True], 0.2), "sees_leader"),
        (([[0, 0], [np.nan, 0]], [0, 0], [True, False], 0.2), "finite"),
        (([[0, 0], [-1.0, 0]], [0, 0], [True, False], 0.2), "non-negative"),
        (([[0, 0], [1.0, 0]], [-1.0, 0], [True, False], 0.2), "non-negative"),
    ],
)
def test_observer_check_refuses_unusable_gains(args, fragment):
    from verify.observers import check_observer_gains

    with pytest.raises(InvalidInput, match=fragment):
        check_observer_gains(*args)


def test_observer_totals_ignore_the_diagonal_and_unseen_leader_gains():
    from verify.observers import check_observer_gains

    # robot 1's diagonal entry and robot 1's leader gain (it does not see the leader) count for
    # nothing: its total is its one link, 0.25 > 0.2
    v = check_observer_gains([[0, 0], [0.25, 9.0]], [0.3, 9.0], [True, False], 0.2)
    assert v.holds and v.witness["smallest_total"] == pytest.approx(0.25)
    assert v.margin == pytest.approx(0.05)


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"t": [[0.0, 1.0]]}, "t, x"),
        ({"x": [[0.0, 1.0]]}, "t, x"),
        ({"alpha": np.zeros((2, 2, 2))}, "alpha"),
        ({"x": [[0.0, 1.0], [np.inf, 1.0]]}, "finite"),
    ],
)
def test_run_checker_refuses_unusable_arrays(kwargs, fragment):
    from verify.run_consistency import check_run_consistency

    args = {"t": [0.0, 1.0], "x": [[0.0, 1.0], [0.0, 1.0]], "alpha": np.zeros((1, 2, 2))}
    args.update(kwargs)
    with pytest.raises(InvalidInput, match=fragment):
        check_run_consistency(
            args["t"], args["x"], [0.0], args["alpha"], schedule=[0.0], initial=[0.0, 1.0]
        )


def test_run_checker_names_the_schedule_and_initial_numbers():
    from verify.run_consistency import check_run_consistency

    t, x, a = [0.0, 1.0, 2.0], [[0.0, 1.0]] * 3, np.zeros((2, 2, 2))
    v = check_run_consistency(t, x, [0.0, 1.0], a, schedule=[0.0, 1.5], initial=[0.0, 1.0])
    c = v.counterexample
    assert (c["first_instant"], c["time"], c["expected_time"]) == (1, 1.0, 1.5)
    assert "instant 1" in v.message and "1.5" in v.message
    v = check_run_consistency(t, x, [0.0, 1.0], a, schedule=[0.0, 1.0], initial=[0.0, 0.7])
    c = v.counterexample
    assert (c["first_agent"], c["coordinate"], c["value"]) == (1, 0, 1.0)
    assert v.holds is False
    v = check_run_consistency(t, x, [0.0, 1.0], a, schedule=[0.0, 1.0], initial=[0.0, 1.0])
    assert v.holds and v.witness == {"instants": 2, "segments": 2, "samples": 3}


# --- the verdicts' JSON contract: condition, tolerance, and the keys scripts read -------------


def test_observer_verdicts_keep_their_contract():
    from verify.observers import CONDITION, check_observer_gains

    good = check_observer_gains([[0, 0], [0.3, 0]], [0.3, 0], [True, False], 0.2).to_dict()
    assert good["condition"] == CONDITION == "observer gains (12)-(13)"
    assert good["tolerance"] == 0.0 and good["witness"] == {"instants": 1, "smallest_total": 0.3}
    assert good["message"] == (
        "every total observer gain exceeds d = 0.2 at all 1 instant(s) (smallest 0.3)"
    )
    alpha = np.zeros((2, 2, 2))
    alpha[:, 1, 0] = [0.3, 0.2]  # equality at instant 1 violates the strict (12)-(13)
    bad = check_observer_gains(alpha, [0.3, 0], [True, False], 0.2).to_dict()
    assert bad["tolerance"] == 0.0 and bad["margin"] == pytest.approx(0.0, abs=1e-15)
    assert bad["counterexample"] == {
        "instant": 1,
        "agent": 1,
        "total": 0.2,
        "bound": 0.2,
        "instants_violating": 1,
    }
    assert bad["message"] == (
        "instant 1, robot 1: total observer gain 0.2 <= d = 0.2 (1 of 2 instants violate (12)-(13))"
    )
    with pytest.raises(InvalidInput, match="alpha, alpha0, bound: expected finite numbers"):
        check_observer_gains([[0, 0], [0.3, 0]], [0.3, 0], [True, False], float("nan"))
    with pytest.raises(InvalidInput, match="alpha, alpha0: gains must be non-negative"):
        check_observer_gains([[0, 0], [-0.3, 0]], [0.3, 0], [True, False], 0.2)


def test_run_consistency_verdicts_keep_their_contract():
    from verify.run_consistency import CONDITION, check_run_consistency

    t, x = [0.0, 0.5, 1.0], [[0.0, -0.5], [0.0, 0.0], [0.0, 0.0]]
    alpha = [[[0, 0], [1, 0]]]
    good = check_run_consistency(t, x, [0.0], alpha, schedule=[0.0], initial=x[0]).to_dict()
    assert good["condition"] == CONDITION and good["tolerance"] == 1e-9
    assert good["margin"] == 0.0 and good["no_margin"] is None
    bad = check_run_consistency(
        t, x, [0.0], [[[0, 0], [2, 0]]], schedule=[0.0], initial=x[0]
    ).to_dict()
    assert bad["condition"] == CONDITION and bad["margin"] is None and bad["no_margin"]
    c = bad["counterexample"]
    assert c["first_failure"] == "solution" and c["first_time"] == 0.25
    assert c["allowed"] == [2.0, 2.0] and c["velocity"] == 1.0 and c["segments_violating"] == 1
    assert bad["message"].startswith("solution: on [0, 0.5] agent 1 moves at 1, but")


# --- the gain conditions: defaults and the holding message ---------------------------------


def test_gain_conditions_default_to_theorem_1_and_a_1e_12_tie_tolerance():
    from verify.gain_conditions import check_gain_conditions

    # three agents, one instant: agent 2 hears agents 0 and 1; agent 1 hears agent 0
    s = [[[1, 0, 0], [1, 1, 0], [1, 1, 1]]]
    alpha = [[[0, 0, 0], [0.5, 0, 0], [0.2, 0.2, 0]]]
    x = [[1.0, 0.0, 0.5], [1.0, 0.0, 0.5]]
    v = check_gain_conditions([0.0, 1.0], x, [0.0], s, alpha, dwell_upper=1.0)
    assert v.condition == "Theorem 1 gain conditions"
    assert v.holds and v.margin == pytest.approx(0.1)  # agent 2: min(0.5, 0.5) - 0.4
    assert v.message == "held at all 1 instants for all 3 agents; smallest margin 0.1"
    # a neighbour 1e-13 away is a tie (case 1 needs a positive total); 1e-11 away is not
    near = [[1.0, 1.0 + 1e-13, 0.5], [1.0, 1.0, 0.5]]
    tied = check_gain_conditions([0.0, 1.0], near, [0.0], s, alpha, dwell_upper=1.0)
    assert tied.witness["case_counts"]["1"] == 1
    apart = [[1.0, 1.0 + 1e-11, 0.5], [1.0, 1.0, 0.5]]
    v = check_gain_conditions([0.0, 1.0], apart, [0.0], s, alpha, dwell_upper=1.0)
    # ... agent 1 is then above its only neighbour by 1e-11: bound 1e-11, far below its 0.5
    assert not v.holds and v.counterexample["first_agent"] == 1
    assert v.counterexample["bound"] == pytest.approx(1e-11, rel=1e-6)
    assert tied.holds and tied.witness["case_counts"] == {"0": 1, "1": 1, "2": 0, "3": 1, "4": 0}


# --- verify's own input validation: the message names the matrix, the entry and the rule ------


@pytest.mark.parametrize(
    ("matrix", "message"),
    [
        ([[1, "a"], [0, 1]], "S: expected a matrix of numbers"),
        ([1, 0, 1], "S: expected a square 2-D matrix, got shape (3,)"),
        ([[1, 0, 0], [0, 1, 0]], "S: expected a non-empty square matrix, got shape (2, 3)"),
        (np.zeros((0, 0)), "S: expected a non-empty square matrix, got shape (0, 0)"),
        ([[1, np.nan], [0, 1]], "S: entries must be 0 or 1, found NaN or infinity"),
        ([[1, 0.5], [0, 1]], "S: entries must be 0 or 1, found 0.5"),
        ([[1, 0, 0], [0, 1, 0], [0, 0, 0]], "S: S[2][2] must be 1, got 0"),
    ],
)
def test_sensing_matrix_refusals_say_what_and_where(matrix, message):
    import re

    from verify.inputs import sensing_matrix

    with pytest.raises(InvalidInput, match=re.escape(message)):
        sensing_matrix(matrix)


def test_sensing_matrices_are_canonical_int8_and_one_size():
    import scipy.sparse as sp

    from verify.inputs import sensing_matrices, sensing_matrix

    out = sensing_matrix(sp.csr_array(np.array([[1.0, 1.0], [0.0, 1.0]])))
    assert out.dtype == np.int8 and out.nnz == 3 and out.has_sorted_indices
    with pytest.raises(
        InvalidInput, match=r"S\[1\]: every matrix of a sequence must have the same"
    ):
        sensing_matrices([np.eye(2), np.eye(3)])
    with pytest.raises(InvalidInput, match="at least one matrix"):
        sensing_matrices([])
    assert len(sensing_matrices(np.eye(2))) == 1  # one matrix is a sequence of one
