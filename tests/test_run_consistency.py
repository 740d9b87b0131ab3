"""verify.run_consistency against hand-made runs whose answer is known."""

import numpy as np
import pytest

from verify.run_consistency import check_run_consistency

ALPHA = np.array([[[0.0, 0.0], [1.0, 0.0]]])  # agent 1 listens to agent 0 with gain 1


def check(t, x, **kw):
    kw.setdefault("schedule", [0.0])
    kw.setdefault("initial", np.asarray(x)[0])
    return check_run_consistency(t, x, [0.0], ALPHA, **kw)


def test_reaching_then_sliding_is_a_solution():
    # agent 1 climbs at speed 1 and meets agent 0 at t = 0.5, then stays (sgn(0) in [-1, 1])
    v = check([0.0, 0.5, 2.0], [[0.0, -0.5], [0.0, 0.0], [0.0, 0.0]])
    assert v.holds and v.witness["segments"] == 2


@pytest.mark.parametrize("speed", [0.5, 1.5, -1.0])
def test_a_speed_other_than_the_gain_is_refused(speed):
    v = check([0.0, 0.5], [[0.0, -0.5], [0.0, -0.5 + 0.5 * speed]])
    c = v.counterexample
    assert not v.holds and c["first_failure"] == "solution" and c["first_agent"] == 1
    assert c["velocity"] == pytest.approx(speed) and c["allowed"] == [1.0, 1.0]


def test_leaving_a_contact_against_the_sign_law_is_refused():
    # from contact, agent 1 drifting up at speed 2 is above agent 0 all the way: the law says -1
    v = check([0.0, 1.0], [[0.0, 0.0], [0.0, 2.0]])
    assert not v.holds and v.counterexample["allowed"] == [-1.0, -1.0]


def test_the_filippov_set_is_used_term_by_term():
    # agent 2 hears agents 0 and 1 (gains 1 and 0.5) and sits on agent 1 while agent 0 is above:
    # sgn(0) in [-1, 1] for the contact only, so its velocity must lie in 1 + 0.5 [-1, 1]
    alpha = np.array([[[0, 0, 0], [0, 0, 0], [1.0, 0.5, 0]]])
    x = [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]  # agent 2 does not move: 0 is outside [0.5, 1.5]
    v = check_run_consistency([0.0, 0.2], x, [0.0], alpha, schedule=[0.0], initial=x[0])
    assert not v.holds and v.counterexample["first_agent"] == 2
    assert v.counterexample["allowed"] == [0.5, 1.5]
    # with both links at contact the set is 1.5 [-1, 1], which holds 0: a Filippov equilibrium
    x = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    assert check_run_consistency([0.0, 0.2], x, [0.0], alpha, schedule=[0.0], initial=x[0]).holds


def test_delayed_signals_are_read_from_the_run_itself():
    # with tau_10 = 1, agent 1 sees agent 0's value of one second ago: agent 0 jumps from its
    # constant history only at t0, so at t in (0, 1) agent 1 still sees x_0(t0) = 1 > x_1
    t = [0.0, 1.0, 2.0]
    x = [[1.0, 0.0], [1.0, 1.0], [1.0, 1.0]]
    delay = np.array([[0.0, 0.0], [1.0, 0.0]])
    assert check(t, x, delay=delay).holds
    moving = [[1.0, 0.0], [3.0, 1.0], [3.0, 2.0]]  # agent 0 moves without gains: refused
    v = check(t, moving, delay=delay)
    assert not v.holds and v.counterexample["first_agent"] == 0


def test_schedule_initial_and_coverage_are_checked_first():
    t, x = [0.0, 0.5], [[0.0, -0.5], [0.0, 0.0]]
    assert check(t, x, schedule=[0.0, 0.1]).counterexample["first_failure"] == "schedule"
    assert check(t, x, schedule=[0.05]).counterexample["first_failure"] == "schedule"
    v = check(t, x, initial=[0.0, -0.4])
    assert v.counterexample["first_failure"] == "initial" and v.counterexample["first_agent"] == 1
    jump = check([0.0, 0.5, 0.5], [[0.0, -0.5], [0.0, 0.0], [0.0, 0.3]])
    assert jump.counterexample["first_failure"] == "coverage"
    late = check_run_consistency(
        t, x, [0.0, 0.5], np.repeat(ALPHA, 2, 0), schedule=[0.0, 0.5], initial=x[0]
    )
    assert late.counterexample["first_failure"] == "coverage"  # the last instant is never run
    assert late.margin is None and late.no_margin


def test_plain_data_it_cannot_use_is_refused():
    from verify.inputs import InvalidInput

    with pytest.raises(InvalidInput, match="real"):
        check([0.0, 1.0], np.array([[0.0, 0.0], [0.0, 1.0]]) * (1 + 1j))
    with pytest.raises(InvalidInput, match="alpha"):
        check_run_consistency(
            [0.0, 1.0],
            [[0.0, 0.0], [0.0, 1.0]],
            [0.0],
            np.zeros((1, 3, 3)),
            schedule=[0.0],
            initial=[0.0, 0.0],
        )
