"""verify.gain_conditions.gain_condition_table value by value: cases, bounds, codes and margins
of one instant written out by hand."""

import numpy as np
import pytest

from verify.gain_conditions import gain_condition_table

# three agents on a line 0 <- 1 <- 2 plus 0 <- 2; states at t_0 = 0: 1.0, 0.4, 0.0
S = np.array([[[1, 1, 1], [0, 1, 1], [0, 0, 1]]])
T = [0.0, 1.0]
X = [[1.0, 0.4, 0.0], [1.0, 0.4, 0.0]]


def table(alpha, **kw):
    kw.setdefault("dwell_upper", 0.5)
    return gain_condition_table(T, X, [0.0], S, np.asarray([alpha], float), **kw)


def test_cases_bounds_totals_and_margins_by_hand():
    alpha = [[0.0, 0.5, 0.5], [0.0, 0.0, 0.3], [0.0, 0.0, 0.0]]
    out = table(alpha)
    assert out["case"].dtype == np.int8 and out["violation"].dtype == np.int8
    assert out["case"][0, :, 0].tolist() == [2, 2, 0]  # above both; above its one; no links
    # agent 0: (x_0 - min) / c = (1 - 0) / 0.5; agent 1: (0.4 - 0) / 0.5
    assert out["bound"][0].tolist() == [pytest.approx(2.0), pytest.approx(0.8), np.inf]
    assert out["total"][0].tolist() == [1.0, 0.3, 0.0]
    assert out["margin"][0].tolist() == [pytest.approx(1.0), pytest.approx(0.5), np.inf]
    assert out["violation"][0].tolist() == [0, 0, 0]


def test_negative_and_stray_gains_are_violated_by_their_own_size():
    negative = table([[0.0, -0.25, 0.5], [0.0, 0.0, 0.3], [0.0, 0.0, 0.0]])
    assert negative["violation"][0].tolist() == [3, 0, 0]
    assert negative["margin"][0, 0] == -0.25
    stray = table([[0.0, 0.5, 0.5], [0.7, 0.0, 0.3], [0.0, 0.0, 0.0]])  # 1 hears 0? no link
    assert stray["violation"][0].tolist() == [0, 4, 0]
    assert stray["margin"][0, 1] == -0.7
    lonely = table([[0.0, 0.5, 0.5], [0.0, 0.0, 0.3], [0.2, 0.0, 0.0]])  # agent 2 has none
    assert lonely["violation"][0, 2] == 4 and lonely["margin"][0, 2] == -0.2
    over = table([[0.0, 1.5, 0.5], [0.0, 0.0, 0.3], [0.0, 0.0, 0.0]])
    assert over["violation"][0, 0] == 1 and over["margin"][0, 0] == pytest.approx(0.0)


def test_equal_neighbours_and_the_tie_tolerance():
    x = [[0.4, 0.4, 0.4 + 1e-13], [0.4, 0.4, 0.4]]  # within 1e-12 (1 + 0.4): equal
    out = gain_condition_table(T, x, [0.0], S, np.zeros((1, 3, 3)), dwell_upper=0.5)
    assert out["case"][0, :2, 0].tolist() == [1, 1]
    assert out["violation"][0, :2].tolist() == [2, 2]  # case 1 needs a positive total
    assert out["margin"][0, :2].tolist() == [-1.0, -1.0]
    apart = [[0.4, 0.4, 0.4 + 3e-12], [0.4, 0.4, 0.4]]  # beyond it: case 3 for agent 1
    out = gain_condition_table(T, apart, [0.0], S, np.zeros((1, 3, 3)), dwell_upper=0.5)
    assert out["case"][0, 1, 0] == 3
    off = 0.1 * (S - np.eye(3))
    fine = gain_condition_table(T, x, [0.0], S, off, dwell_upper=0.5)
    assert fine["violation"][0, :2].tolist() == [0, 0] and fine["margin"][0, 0] == np.inf


def test_the_theorem_picks_the_denominator_and_the_delays():
    alpha = [[0.0, 0.5, 0.5], [0.0, 0.0, 0.3], [0.0, 0.0, 0.0]]
    assert table(alpha)["bound"][0, 0] == pytest.approx(2.0)  # Theorem 1 by default: c = 0.5
    assert table(alpha, delay=0.7)["bound"][0, 0] == pytest.approx(2.0)  # Theorem 1: no delay
    delayed = table(alpha, delay=0.7, theorem=2)
    assert delayed["bound"][0, 0] == pytest.approx(1.0 / 0.7)  # max(c, r) = 0.7
    assert table(alpha, theorem=2)["bound"][0, 0] == pytest.approx(2.0)  # r = 0 by default
    per_link = np.zeros((3, 3))
    per_link[0, 2] = 0.7
    assert table(alpha, delay=per_link, theorem=2)["bound"][0, 0] == pytest.approx(1.0 / 0.7)


def test_the_verdict_names_instant_agent_reason_and_the_worst_place():
    from verify.gain_conditions import check_gain_conditions

    t, x = [0.0, 1.0, 2.0], [[1.0, 0.4, 0.0]] * 3
    good = [[0.0, 0.5, 0.5], [0.0, 0.0, 0.3], [0.0, 0.0, 0.0]]
    tight = [[0.0, 0.5, 0.5], [0.0, 0.0, 0.7], [0.0, 0.0, 0.0]]  # agent 1: margin 0.1
    mats = np.concatenate([S, S])
    ok = check_gain_conditions(t, x, [0.0, 1.0], mats, [good, tight], dwell_upper=0.5)
    assert ok.holds and ok.condition == "Theorem 1 gain conditions"
    assert ok.tolerance == 0.0 and ok.margin == pytest.approx(0.1)
    assert (ok.witness["worst_instant"], ok.witness["worst_agent"]) == (1, 1)
    assert (ok.witness["instants"], ok.witness["agents"]) == (2, 3)
    assert ok.witness["case_counts"] == {"0": 2, "1": 0, "2": 4, "3": 0, "4": 0}
    assert ok.message == "held at all 2 instants for all 3 agents; smallest margin 0.1"
    over = [[0.0, 0.5, 0.5], [0.0, 0.0, 0.9], [0.0, 0.0, 0.0]]
    bad = check_gain_conditions(t, x, [0.0, 1.0], mats, [good, over], dwell_upper=0.5)
    assert bad.holds is False and bad.tolerance == 0.0
    assert bad.condition == "Theorem 1 gain conditions"
    assert bad.margin == pytest.approx(-0.1)
    assert bad.counterexample == {
        "first_instant": 1,
        "first_time": 1.0,
        "first_agent": 1,
        "total": pytest.approx(0.9),
        "bound": pytest.approx(0.8),
        "reason": "total gain not below the bound",
        "violations": 1,
    }
    assert bad.message == (
        "violated at instant 1 (t = 1 s), agent 1: total gain not below the bound "
        "(total 0.9, bound 0.8); 1 violation(s) in all"
    )
    equal = [[0.4, 0.4, 0.4]] * 3
    zero = check_gain_conditions(t, equal, [0.0], S, np.zeros((1, 3, 3)), dwell_upper=0.5)
    assert zero.margin == -1.0 and zero.counterexample["reason"].startswith("case 1 needs")
    none = check_gain_conditions(
        t, x, [], np.zeros((0, 3, 3)), np.zeros((0, 3, 3)), dwell_upper=0.5
    )
    assert not none.holds and none.margin is None and none.tolerance == 0.0
    assert none.counterexample == {"first_instant": None, "reason": "no switching instants"}
    assert none.message == "no switching instants with gains: nothing was checked"
    assert none.no_margin == "nothing was checked"
    delayed = check_gain_conditions(t, x, [0.0], S, [good], dwell_upper=0.5, theorem=2, delay=0.7)
    assert delayed.condition == "Theorem 2 gain conditions"
    assert delayed.holds and delayed.margin == pytest.approx(0.4 / 0.7 - 0.3, rel=1e-12)


# --- delays, ties, stray gains and what the verdict reports ---------------------------------

GOOD = [[0.0, 0.5, 0.5], [0.0, 0.0, 0.3], [0.0, 0.0, 0.0]]


def test_the_largest_delay_is_over_links_for_any_number_of_agents():
    from verify.gain_conditions import check_gain_conditions

    # two agents, one scalar delay above c: r = 0.7 bounds (x_1 - x_0) / max(c, r)
    s2, x2 = np.array([[[1, 0], [1, 1]]]), [[0.0, 0.7], [0.0, 0.7]]
    two = gain_condition_table(T, x2, [0.0], s2, np.zeros((1, 2, 2)), dwell_upper=0.5,
                               delay=0.7, theorem=2)  # fmt: skip
    assert two["bound"][0, 1] == pytest.approx(1.0)
    # a large tau_ll on the diagonal is no link's delay: r = 0.7, not 0.9
    tau = np.full((3, 3), 0.7)
    np.fill_diagonal(tau, 0.9)
    assert table(GOOD, delay=tau, theorem=2)["bound"][0, 0] == pytest.approx(1.0 / 0.7)
    # one agent with a (1, 1) delay matrix: no link, no delay, no bound
    one = check_gain_conditions(T, [[0.0], [0.0]], [0.0], [[[1]]], [[[0.0]]], dwell_upper=0.5,
                                delay=[[0.3]], theorem=2)  # fmt: skip
    assert one.holds and one.margin is None


def test_theorem_1_reads_the_current_values_whatever_delay_is_given():
    # the states move: at t_k = 1 under Theorem 2 agent 0 reads x_1(1 - 0.7) = 0.55 (the samples
    # interpolated), under Theorem 1 x_1(1) = 0.9; agent 0, at 1.0, is above it either way
    t, x = [0.0, 1.0], [[1.0, 0.4, 0.0], [1.0, 0.9, 0.0]]
    s = np.array([[[1, 1, 0], [0, 1, 0], [0, 0, 1]]])
    one = gain_condition_table(t, x, [1.0], s, np.zeros((1, 3, 3)), dwell_upper=0.5, delay=0.7)
    assert one["bound"][0, 0] == pytest.approx(0.1 / 0.5)
    two = gain_condition_table(t, x, [1.0], s, np.zeros((1, 3, 3)), dwell_upper=0.5, delay=0.7,
                               theorem=2)  # fmt: skip
    assert two["bound"][0, 0] == pytest.approx(0.45 / 0.7)


def test_an_agent_between_its_neighbours_is_case_4_bounded_by_the_nearer_one():
    # agent 1 at 0.4 hears 0 (at 1.0) and 2 (at 0.0): case 4, bound min(0.6, 0.4) / c
    s = np.array([[[1, 0, 0], [1, 1, 1], [0, 0, 1]]])
    out = gain_condition_table(T, X, [0.0], s, np.zeros((1, 3, 3)), dwell_upper=0.5)
    assert out["case"][0, 1, 0] == 4 and out["bound"][0, 1] == pytest.approx(0.8)
    assert out["bound"].dtype == np.float64 and out["margin"].dtype == np.float64


def test_the_tie_tolerance_is_relative_to_one_plus_the_largest_state():
    # states near 100: values within 1e-12 (1 + 100) = 1.01e-10 of the agent's are its own
    s = np.array([[[1, 1, 0], [0, 1, 0], [0, 0, 1]]])
    for gap, case in ((5e-11, 1), (1.015e-10, 2)):
        x = [[100.0 + gap, 100.0, 0.0]] * 2
        out = gain_condition_table(T, x, [0.0], s, np.zeros((1, 3, 3)), dwell_upper=0.5)
        assert out["case"][0, 0, 0] == case, gap


def test_a_stray_gain_of_exactly_one_is_a_stray_gain():
    stray = table([[0.0, 0.5, 0.5], [1.0, 0.0, 0.3], [0.0, 0.0, 0.0]])
    assert stray["violation"][0, 1] == 4 and stray["margin"][0, 1] == -1.0


def test_the_table_names_the_array_it_cannot_use():
    from verify.inputs import InvalidInput

    with pytest.raises(InvalidInput, match=r"^matrices: expected \(1, 3, 3\)"):
        gain_condition_table(T, X, [0.0], np.ones((2, 3, 3)), np.zeros((1, 3, 3)), dwell_upper=1)
    with pytest.raises(InvalidInput, match=r"^alpha: expected \(1, 3, 3\)"):
        gain_condition_table(T, X, [0.0], S, np.zeros((1, 2, 2)), dwell_upper=1)


def test_the_verdict_passes_its_theorem_delay_and_tie_tolerance_on():
    from verify.gain_conditions import check_gain_conditions

    t, x = [0.0, 1.0], [[1.0, 0.4, 0.0], [1.0, 0.9, 0.0]]
    s = np.array([[[1, 1, 0], [0, 1, 0], [0, 0, 1]]])
    a = np.zeros((1, 3, 3))
    a[0, 0, 1] = 0.15  # below 0.1 / 0.5 = 0.2 (Theorem 1) and 0.45 / 0.7 (Theorem 2)
    first = check_gain_conditions(t, x, [1.0], s, a, dwell_upper=0.5, delay=0.7)
    assert first.margin == pytest.approx(0.05) and first.no_margin == ""
    second = check_gain_conditions(t, x, [1.0], s, a, dwell_upper=0.5, delay=0.7, theorem=2)
    assert second.margin == pytest.approx(0.45 / 0.7 - 0.15)
    assert second.condition == "Theorem 2 gain conditions"
    # no delay given under Theorem 2: r = 0, so the bound is Theorem 1's
    plain = check_gain_conditions(t, x, [1.0], s, a, dwell_upper=0.5, theorem=2)
    assert plain.margin == pytest.approx(0.05)
    # a tie tolerance wide enough makes agent 0 equal to its neighbour: case 1, no bound
    wide = check_gain_conditions([0.0, 1.0], [[0.4 + 1e-6, 0.4, 0.0]] * 2, [0.0], s, a,
                                 dwell_upper=0.5, tie_tolerance=1e-5)  # fmt: skip
    assert wide.holds and wide.margin is None and wide.witness["case_counts"]["1"] == 1
    assert wide.no_margin == (
        "no bound applied: every agent was equal to all its neighbours (case 1) or had none, "
        "at every instant"
    )


def test_the_verdict_reports_the_worst_place_and_its_condition_when_nothing_was_checked():
    from verify.gain_conditions import check_gain_conditions

    # worst at instant 0, agent 1 (instant and agent differ)
    t, x = [0.0, 1.0, 2.0], [[1.0, 0.4, 0.0]] * 3
    tight = [[0.0, 0.5, 0.5], [0.0, 0.0, 0.7], [0.0, 0.0, 0.0]]
    ok = check_gain_conditions(t, x, [0.0, 1.0], np.concatenate([S, S]), [tight, GOOD],
                               dwell_upper=0.5)  # fmt: skip
    assert (ok.witness["worst_instant"], ok.witness["worst_agent"]) == (0, 1)
    none = check_gain_conditions(T, X, [], np.zeros((0, 3, 3)), np.zeros((0, 3, 3)),
                                 dwell_upper=0.5)  # fmt: skip
    assert none.holds is False and none.condition == "Theorem 1 gain conditions"
