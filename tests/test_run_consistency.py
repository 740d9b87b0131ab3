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


# --- exact tolerances, keys and messages ----------------------------------------------------


def follower(excess, h=0.5, gain=1.0):
    """Agent 0 still at 10, agent 1 follows it at ``gain`` with speed ``gain (1 + excess)`` over
    [0, h]; agent 1 listens to agent 0 only, so its gains sum to ``gain``."""
    x = [[[10.0], [0.0]], [[10.0], [gain * (1.0 + excess) * h]]]
    alpha = np.asarray(ALPHA) * gain
    return check_run_consistency([0.0, h], x, [0.0], alpha, schedule=[0.0], initial=x[0])


def test_the_velocity_tolerance_is_relative_to_the_agents_gains():
    # allowed: velocity_rtol (1e-9) of the agent's gain sum, plus the samples' rounding
    # 8 eps ((max |x| + |v| max |t|) / h + |v|) = 8 eps ((0.5 gain + 0.5 gain) / 0.5 + gain)
    # = 24 eps gain
    for gain in (1.0, 1e-6, 1e-12):
        allowed = 1e-9 + 24 * np.finfo(float).eps
        assert follower(0.98 * allowed, gain=gain).holds, gain
        refused = follower(1.02 * allowed, gain=gain)
        assert not refused.holds, gain
        assert refused.counterexample["velocity"] == pytest.approx(
            gain * (1 + 1.02 * allowed), rel=1e-12
        )
        assert refused.counterexample["allowed"] == [gain, gain]


@pytest.mark.parametrize("key", ["t", "x", "switch_times", "alpha", "schedule", "initial", "delay"])
def test_each_refused_array_is_named(key):
    from verify.inputs import InvalidInput

    args = {
        "t": [0.0, 0.5],
        "x": [[0.0, -0.5], [0.0, 0.0]],
        "switch_times": [0.0],
        "alpha": ALPHA,
        "schedule": [0.0],
        "initial": [0.0, -0.5],
        "delay": 0.0,
    }

    def check_with(value):
        given = {**args, key: value}
        positional = [given.pop(k) for k in ("t", "x", "switch_times", "alpha")]
        return check_run_consistency(*positional, **given)

    for bad in (np.asarray(args[key], dtype=float) * 1j, "a"):  # complex, then not a number
        with pytest.raises(InvalidInput, match=rf"^{key}: expected real numbers"):
            check_with(bad)
    with pytest.raises(InvalidInput, match=rf"^{key}: expected finite numbers"):
        check_with(np.full(np.shape(args[key]), np.nan))


def test_schedule_and_initial_tolerances_scale_with_the_data():
    t, x = [0.0, 1000.0], [[[9.0], [9.0]], [[9.0], [9.0]]]  # at rest, together: a solution
    tol = 1e-9 * 1001  # time tolerance 1e-9 (1 + max |t|)
    gains = np.zeros((1, 2, 2))
    near = check_run_consistency(t, x, [0.9 * tol], gains, schedule=[0.0], initial=x[0])
    assert near.holds, near.message
    far = check_run_consistency(t, x, [1.1 * tol], gains, schedule=[0.0], initial=x[0])
    assert far.counterexample == {
        "first_failure": "schedule",
        "first_instant": 0,
        "time": 1.1 * tol,
        "expected_time": 0.0,
    }
    count = check_run_consistency(t, x, [0.0], gains, schedule=[0.0, 1.0], initial=x[0])
    assert count.counterexample == {
        "first_failure": "schedule",
        "instants": 1,
        "expected_instants": 2,
    }
    atol = 1e-9 * 10  # state tolerance 1e-9 (1 + max |x|)
    ok = check_run_consistency(t, x, [0.0], gains, schedule=[0.0], initial=[[9 + 0.9 * atol]] * 2)
    assert ok.holds
    off = check_run_consistency(
        t, x, [0.0], gains, schedule=[0.0], initial=[[9.0], [9 + 1.1 * atol]]
    )
    assert off.counterexample == {
        "first_failure": "initial",
        "first_agent": 1,
        "coordinate": 0,
        "value": 9.0,
    }
    flat = check_run_consistency(t, x, [0.0], gains, schedule=[0.0], initial=[9.0, 9.0])
    assert flat.holds  # (N,) initial for scalar states
    shape = check_run_consistency(t, x, [0.0], gains, schedule=[0.0], initial=[9.0] * 4)
    assert shape.message == "initial: expected initial states of shape (2, 1)"


def test_coverage_keys_and_messages():
    gains = np.zeros((1, 2, 2))
    rest = [[0.0, 0.0]] * 3
    span = check_run_consistency(
        [0.1, 1.0, 2.0], rest, [0.0], gains, schedule=[0.0], initial=[0, 0]
    )
    assert span.counterexample == {"first_failure": "coverage", "first_time": 0.1, "last_time": 2.0}
    assert span.message == "coverage: the samples span [0.1, 2] but the instants [0, 0]"
    back = check_run_consistency(
        [0.0, 1.0, 0.5], rest, [0.0], gains, schedule=[0.0], initial=[0, 0]
    )
    assert back.message == "coverage: expected at least two non-decreasing sample times, got 3"
    one = check_run_consistency([0.0], rest[:1], [0.0], gains, schedule=[0.0], initial=[0, 0])
    assert one.counterexample["first_failure"] == "coverage"
    x = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
    still = check_run_consistency(
        [0.0, 0.5, 0.5, 1.0], x, [0.0], gains, schedule=[0.0], initial=x[0]
    )
    assert still.holds  # a repeated time with one state is no jump
    assert still.witness == {"instants": 1, "segments": 2, "samples": 4}
    assert still.message == (
        "the 1 instants are the problem's, x(t0) is its initial state, and all 2 segments "
        "follow the sign law under the recorded gains"
    )
    x[2] = [0.0, 1.0]
    jump = check_run_consistency(
        [0.0, 0.5, 0.5, 1.0], x, [0.0], gains, schedule=[0.0], initial=x[0]
    )
    assert jump.counterexample == {"first_failure": "coverage", "first_sample": 1, "time": 0.5}
    assert "(samples 1 and 2)" in jump.message


def test_solution_failures_name_segment_agent_and_interval():
    early = check_run_consistency(
        [0.0, 1.0],
        [[0.0, 0.0], [0.0, 0.0]],
        [0.5],
        np.zeros((1, 2, 2)),
        schedule=[0.5],
        initial=[0, 0],
    )
    assert early.counterexample["first_failure"] == "coverage"  # t0 is not the first instant
    # agent 1 stands still twice where its law says move at 1: two segments, one agent
    x = [[[1.0], [0.0]], [[1.0], [0.0]], [[1.0], [0.0]]]
    v = check_run_consistency([0.0, 0.5, 1.0], x, [0.0], ALPHA, schedule=[0.0], initial=x[0])
    ce = v.counterexample
    assert (ce["first_agent"], ce["coordinate"], ce["instant"], ce["velocity"]) == (1, 0, 0, 0.0)
    assert ce["segments_violating"] == 2 and ce["first_time"] == 0.25
    assert v.message == (
        "solution: on [0, 0.5] agent 1 moves at 0, but its sign law under the gains of "
        "instant 0 allows [1, 1]"
    )
    assert (v.condition, v.tolerance, v.margin) == (
        "the run is a solution of the closed loop",
        1e-9,
        None,
    )
    assert v.no_margin == "a structural check: the run either is a solution or is not"


def test_a_gain_on_the_diagonal_adds_no_slack():
    """alpha_ll multiplies sgn(x_l - x_l) = sgn(0): it must not widen agent l's Filippov set."""
    x = [[[1.0], [0.0]], [[1.0], [0.0]]]
    gains = np.array([[[0.0, 0.0], [1.0, 5.0]]])  # a tampered diagonal
    v = check_run_consistency([0.0, 0.5], x, [0.0], gains, schedule=[0.0], initial=x[0])
    assert not v.holds and v.counterexample["allowed"] == [1.0, 1.0]


# --- counting, starts, repeated samples, input errors and the tolerances ----------------------


@pytest.mark.parametrize("block", [None, 1, 5])
def test_violating_segments_are_counted_over_every_instant_and_block(monkeypatch, block):
    # agent 1 must follow agent 0 (at 10) at speed 1; it stands still on three segments, two
    # under instant 0 and one under instant 1, then follows correctly through instant 2; in
    # one block, one segment per block (a block of 1 value), or two segments per block
    from verify import run_consistency

    if block is not None:
        monkeypatch.setattr(run_consistency, "_CHUNK", block)
    t = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]
    x = [[[10.0], [v]] for v in (0.0, 0.0, 0.0, 0.0, 0.5, 1.0)]
    alpha = np.repeat(ALPHA, 3, axis=0)
    v = check_run_consistency(t, x, [0.0, 1.0, 2.0], alpha, schedule=[0.0, 1.0, 2.0], initial=x[0])
    assert not v.holds and v.counterexample["segments_violating"] == 3
    assert v.counterexample["first_time"] == 0.25


def test_a_run_that_starts_away_from_zero_is_read_from_its_own_start():
    x = [[[1.0], [0.0]], [[1.0], [0.5]]]
    v = check_run_consistency([1.0, 1.5], x, [1.0], ALPHA, schedule=[1.0], initial=x[0])
    assert v.holds, v.message


def test_a_repeated_sample_of_a_nonzero_state_is_no_jump():
    x = [[[1.0], [0.0]], [[1.0], [0.5]], [[1.0], [0.5]], [[1.0], [0.75]]]
    v = check_run_consistency([0.0, 0.5, 0.5, 0.75], x, [0.0], ALPHA, schedule=[0.0], initial=x[0])
    assert v.holds and v.witness["segments"] == 2, v.message


def test_states_of_one_dimension_and_a_misshapen_delay_are_named():
    from verify.inputs import InvalidInput

    with pytest.raises(InvalidInput, match=r"t, x: expected \(T,\) and \(T, N, n\), got \(2,\)"):
        check_run_consistency([0.0, 1.0], [0.0, 1.0], [0.0], ALPHA, schedule=[0.0], initial=[0])
    with pytest.raises(InvalidInput, match=r"delay: expected one number or \(2, 2\), got shape"):
        check([0.0, 0.5], [[0.0, -0.5], [0.0, 0.0]], delay=[0.1, 0.2, 0.3])


def test_every_gain_halved_is_refused_at_every_magnitude_down_to_1e_12():
    """A run of six agents whose gains run from 1 down to 1e-12 of the largest (agent l's gains
    are 10^(-2.4 l)); two of them meet and slide.  Halving any one gain of the run - every
    (instant, link) in turn - is refused, and the genuine run is accepted."""
    import scipy.sparse as sp

    from optcoord.consensus.gains import GainResult
    from optcoord.consensus.simulation import simulate_event_driven
    from optcoord.model.network import SwitchingSequence

    n = 6
    links = [(0, 1), (0, 2), (1, 0), (1, 3), (2, 4), (3, 5), (4, 0), (4, 5), (5, 1), (5, 4)]
    s = np.eye(n, dtype=int)
    for l, j in links:
        s[l, j] = 1
    seq = SwitchingSequence([s, s], 0.5, periodic=True)
    scale = 10.0 ** (-2.4 * np.arange(n))  # 1 ... 1e-12
    rng = np.random.default_rng(5)
    gains = [np.zeros((n, n)), np.zeros((n, n))]
    for k in range(2):
        for l, j in links:
            gains[k][l, j] = scale[l] * rng.uniform(0.5, 1.0)

    def rule(k, t, x, seen):
        return GainResult(
            "optimal", True, "fixed", k, t, gains[k % 2], np.zeros(n), np.zeros(n),
            np.zeros((n, 1), np.int8),
        )  # fmt: skip

    x0 = [0.0, 0.05, -0.2, 1.0, 0.5, -1.0]
    run = simulate_event_driven(seq, x0, rule, horizon=2.0)
    assert run.success
    alpha = [sp.csr_array(a) for a in run.alpha]

    def verdict(matrices):
        schedule = seq.switching_times(float(run.t[-1]))
        return check_run_consistency(
            run.t, run.x, run.switch_times, matrices, schedule=schedule, initial=x0
        )

    assert verdict(alpha).holds
    # agents 0 and 1 meet and slide together (a contact: its term is anywhere in [-a, a])
    slid = np.abs(run.x[:, 0, 0] - run.x[:, 1, 0]) < 1e-15
    assert slid[-1] and not slid[0]
    tried = 0
    for k, a in enumerate(alpha):
        coo = a.tocoo()
        for l, j, value in zip(coo.row, coo.col, coo.data, strict=True):
            tampered = list(alpha)
            changed = a.toarray()
            changed[l, j] = value / 2
            tampered[k] = sp.csr_array(changed)
            refused = verdict(tampered)
            assert not refused.holds, (k, l, j, value)
            assert refused.counterexample["first_agent"] == l
            tried += 1
    assert tried == len(alpha) * len(links) == 40


def test_the_contact_threshold_is_1e_11_of_the_state_scale():
    """Agent 1 stays just below agent 0 (at 10) although it listens to it at gain 1: a
    contact (its term anywhere in [-1, 1]) only when the gap is within 1e-11 (1 + 10)."""
    for gap, holds in ((5e-12, True), (1e-10, True), (1.2e-10, False), (5e-10, False)):
        x = [[[10.0], [10.0 - gap]], [[10.0], [10.0 - gap]]]
        v = check_run_consistency([0.0, 0.5], x, [0.0], ALPHA, schedule=[0.0], initial=x[0])
        assert v.holds is holds, gap


def test_the_rounding_allowance_is_eight_ulps_of_the_samples_scale():
    """An agent with no gains (law velocity 0) drifting by a few ulps: refused past the documented
    rounding term ``8 eps ((max |x| + |v| max |t|) / h + |v|)`` and accepted within it (agent 1
    follows agent 0 at speed 1, far below it)."""
    h, eps = 1e-3, np.finfo(float).eps
    for factor, holds in ((0.75, True), (1.5, False)):
        bound = 8 * eps * (1.0 / h)  # the other terms are below 1e-15 of it here
        drift = np.nextafter(1.0, 2.0) - 1.0
        steps = round(factor * bound * h / drift)  # a whole number of ulps of 1.0
        x = [[[1.0], [-5.0]], [[1.0 + steps * drift], [-5.0 + h]]]
        v = check_run_consistency([0.0, h], x, [0.0], ALPHA, schedule=[0.0], initial=x[0])
        assert v.holds is holds, factor
        if not holds:
            assert v.counterexample["first_agent"] == 0
