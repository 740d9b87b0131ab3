import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from problems import SEQUENCE_5

from optcoord.consensus.contact_surface import Contact
from optcoord.consensus.contacts import contact_velocities
from optcoord.consensus.gains import GainResult, GainSettings, GainSynthesizer
from optcoord.consensus.simulation import simulate_event_driven, simulate_fixed_step
from optcoord.model.network import SwitchingSequence
from verify.completeness import check_sequence
from verify.lyapunov import check_extremes_monotone, check_sign_consensus_lyapunov

S5 = SEQUENCE_5
EXAMPLE_1 = SwitchingSequence(S5, 0.1, periodic=True)
X0 = [0.01, -0.01, 0.1]


def fixed(alpha):
    """A gain rule that always returns the same gains (state independent)."""
    a = np.asarray(alpha, dtype=float)

    def rule(k, t, x, seen):
        n = len(x)
        return GainResult(
            "optimal", True, "fixed", k, t, a, np.zeros(n), np.zeros(n), np.zeros((n, 1), np.int8)
        )

    return rule


def test_follower_reaches_leader_in_closed_form_time_and_slides():
    seq = SwitchingSequence([[[1, 0], [1, 1]]], 10.0)
    # leader 0 still; follower 1 at distance 0.3 with gain 0.4: meets at t = 0.75, then stays
    tr = simulate_event_driven(seq, [0.0, -0.3], fixed([[0, 0], [0.4, 0]]), horizon=2.0)
    np.testing.assert_allclose(tr.at([0.5])[0, :, 0], [0.0, -0.3 + 0.2], atol=1e-15)
    assert np.abs(tr.t - 0.75).min() < 1e-15  # the meeting is an event, found in closed form
    np.testing.assert_allclose(tr.at([0.75, 1.5, 2.0])[:, 1, 0], [0.0, 0.0, 0.0], atol=1e-14)


def test_a_slow_follower_cannot_stick_to_a_fast_leader():
    # 0 follows 2 upwards at speed 1; 1 follows 0 with gain 0.5 < 1: after meeting, 1 falls behind
    seq = SwitchingSequence([[[1, 0, 1], [1, 1, 0], [0, 0, 1]]], 10.0)
    tr = simulate_event_driven(
        seq, [0.0, 0.5, 10.0], fixed([[0, 0, 1.0], [0.5, 0, 0], [0, 0, 0]]), horizon=3.0
    )
    # 1 moves down to meet 0 moving up: 0.5 = 1.5 t -> t = 1/3 at x = 1/3; then 1 moves up at 0.5
    np.testing.assert_allclose(tr.at([1 / 3])[0, :2, 0], [1 / 3, 1 / 3], atol=1e-12)
    np.testing.assert_allclose(tr.at([3.0])[0, :2, 0], [3.0, 1 / 3 + 0.5 * (3 - 1 / 3)], atol=1e-12)


def test_contact_conventions():
    # a follower keeps up with a leader slower than its gain: equivalent control s = e / a
    np.testing.assert_allclose(
        contact_velocities(np.array([0.5, 0.0]), [Contact(1, 0, 1.0)]), [0.5, 0.5]
    )
    # a mutual pair shares one surface: s_10 = -s_01, the pair moves at the mean drive
    np.testing.assert_allclose(
        contact_velocities(np.array([0.6, 0.0]), [Contact(0, 1, 1.0, 1.0)]), [0.3, 0.3]
    )
    # pushed apart harder than the pair can hold: they separate, each feeling the other's sign
    np.testing.assert_allclose(
        contact_velocities(np.array([3.0, 0.0]), [Contact(0, 1, 1.0, 1.0)]), [2.0, 1.0]
    )
    # sliding along a delayed signal of slope 0.3 with gain 1
    np.testing.assert_allclose(
        contact_velocities(np.array([0.0]), [Contact(0, -1, 1.0, slope=0.3)]), [0.3]
    )
    # a directed cycle at rest stays at rest (the least-motion tie-break)
    np.testing.assert_allclose(
        contact_velocities(
            np.zeros(3), [Contact(0, 1, 1.0), Contact(1, 2, 1.0), Contact(2, 0, 1.0)]
        ),
        0.0,
        atol=1e-9,
    )


def test_example_1_standard_gains_never_reach_consensus():
    synth = GainSynthesizer(EXAMPLE_1, settings=GainSettings(objective="standard"))
    tr = simulate_event_driven(EXAMPLE_1, X0, synth, horizon=30.0)
    late = tr.spread[tr.t >= 3.0]
    assert late.min() >= 0.01 - 1e-12  # bounded away from zero forever (the report's Figure 1)
    verdict = check_sign_consensus_lyapunov(
        tr.t, tr.x, tr.switch_times, [S5[i] for i in tr.matrix_index]
    )
    assert not verdict.holds and verdict.counterexample["first_failure"] == "contraction"
    assert check_extremes_monotone(tr.t, tr.x).holds


@pytest.mark.parametrize("objective", ["balanced", "fastest", "report"])
def test_example_1_theorem_1_gains_reach_consensus(objective):
    synth = GainSynthesizer(EXAMPLE_1, settings=GainSettings(objective=objective))
    tr = simulate_event_driven(EXAMPLE_1, X0, synth, horizon=30.0)
    assert tr.success and tr.spread[-1, 0] < 1e-7 * tr.spread[0, 0]
    verdict = check_sign_consensus_lyapunov(
        tr.t, tr.x, tr.switch_times, [S5[i] for i in tr.matrix_index]
    )
    assert verdict.holds, verdict.message


def random_delayed_network(seed, n=5, k=4):
    rng = np.random.default_rng(seed)
    mats = []
    while not mats or not check_sequence(mats, periodic=True).holds:
        mats = []
        for _ in range(k):
            m = (rng.random((n, n)) < 0.35).astype(int)
            np.fill_diagonal(m, 1)
            mats.append(m)
    tau = rng.uniform(0.0, 0.07, (n, n))
    np.fill_diagonal(tau, 0.0)
    dwell = rng.uniform(0.05, 0.15, k)
    return SwitchingSequence(mats, dwell, periodic=True, delay=tau), rng.normal(size=(n, 1))


def test_fixed_step_converges_to_the_event_driven_solution():
    seq, x0 = random_delayed_network(5)
    rule = lambda: GainSynthesizer(seq, theorem=2, settings=GainSettings(objective="standard"))  # noqa: E731
    exact = simulate_event_driven(seq, x0, rule(), horizon=3.0)
    grid = np.linspace(0.0, 3.0, 601)
    errors = []
    for h in (1e-2, 1e-3, 1e-4):
        approx = simulate_fixed_step(seq, x0, rule(), horizon=3.0, step=h)
        errors.append(np.abs(approx.at(grid) - exact.at(grid)).max())
    assert errors[2] < errors[1] < errors[0]
    assert errors[2] < 2e-3  # O(h) chattering and crossing-time errors


def test_undelayed_fixed_step_is_plain_euler_and_never_reads_the_history(monkeypatch):
    # a slow reference Euler, written here, on the gains the run held; and no history lookup
    # on a network without delays (that lookup once took 80% of the fixed step's time)
    from optcoord.consensus import trajectory

    def refuse(*args):
        raise AssertionError("the history was read on a network without delays")

    monkeypatch.setattr(trajectory.SignalHistory, "signal", refuse)
    h = 0.01
    run = simulate_fixed_step(EXAMPLE_1, X0, GainSynthesizer(EXAMPLE_1), horizon=0.35, step=h)
    x = np.array(X0, dtype=float)
    for k in range(35):
        alpha = run.alpha[k // 10].toarray()
        x = x + h * np.array([alpha[i] @ np.sign(x - x[i]) for i in range(3)])
        np.testing.assert_allclose(run.x[k + 1, :, 0], x, rtol=0, atol=1e-14)


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 10_000))
@example(4414)  # a slow one: the spread halves about every 10 s (1e-3 is reached after 60 s)
def test_delayed_runs_under_theorem_2_gains_reach_consensus(seed):
    # Theorem 2 gives consensus, not a rate: over 12 s the spread must shrink (by half at
    # least) and the extremes never move outwards; most runs are at 1e-3 of it by then
    seq, x0 = random_delayed_network(seed)
    synth = GainSynthesizer(seq, theorem=2)
    tr = simulate_event_driven(seq, x0, synth, horizon=12.0)
    assert tr.success
    assert tr.spread[-1, 0] < 0.5 * tr.spread[0, 0]
    assert check_extremes_monotone(tr.t, tr.x, delay_bound=seq.delay_bound).holds


def random_run(seed, objective):
    """A random network of 2-5 agents with two-dimensional states, run for 3 s."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 6))
    mats = []
    for _ in range(int(rng.integers(1, 4))):
        m = (rng.random((n, n)) < 0.5).astype(int)
        np.fill_diagonal(m, 1)
        mats.append(m)
    seq = SwitchingSequence(mats, rng.uniform(0.05, 0.3, len(mats)), periodic=True)
    x0 = rng.normal(size=(n, 2))
    synth = GainSynthesizer(seq, settings=GainSettings(objective=objective))
    return simulate_event_driven(seq, x0, synth, horizon=3.0), n


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from(["standard", "balanced", "report"]))
@example(seed=67, objective="balanced")  # HiGHS presolve called the contact MILP infeasible
def test_extremes_are_monotone_on_every_run(seed, objective):
    tr, n = random_run(seed, objective)
    assert tr.success
    assert check_extremes_monotone(tr.t, tr.x).holds
    assert np.all(np.diff(tr.t) >= 0) and tr.x.shape == (tr.t.size, n, 2)


def test_event_limit_is_a_status():
    synth = GainSynthesizer(EXAMPLE_1, settings=GainSettings(objective="standard"))
    tr = simulate_event_driven(EXAMPLE_1, X0, synth, horizon=30.0, max_events=10)
    assert tr.status == "event_limit" and not tr.success and "10 events" in tr.message


def test_infeasible_gains_stop_the_run_with_the_reason():
    synth = GainSynthesizer(EXAMPLE_1, settings=GainSettings(link_lower=10.0))
    tr = simulate_event_driven(EXAMPLE_1, X0, synth, horizon=1.0)
    assert tr.status == "gain_failed" and "agent 1" in tr.message and "instant 0" in tr.message


def test_inaccurate_lp_gains_make_an_inaccurate_run(monkeypatch):
    from optcoord.consensus.link_lp import LinkLP

    original = LinkLP.solve

    def rough(self, *args):
        values, status = original(self, *args)
        return values, "optimal_inaccurate" if status == "optimal" else status

    monkeypatch.setattr(LinkLP, "solve", rough)
    seq = EXAMPLE_1
    synth = GainSynthesizer(seq, settings=GainSettings(method="lp"))
    traj = simulate_event_driven(seq, [0.01, -0.01, 0.1], synth, horizon=1.0)
    assert traj.status == "inaccurate" and not traj.success
    assert "solved inaccurately" in traj.message and "instants [0, 1, 2" in traj.message
    assert {r.status for r in traj.gain_results} == {"inaccurate"}
    # the same run with accurate solves completes
    monkeypatch.setattr(LinkLP, "solve", original)
    traj = simulate_event_driven(seq, [0.01, -0.01, 0.1], synth, horizon=1.0)
    assert traj.status == "completed" and traj.success


def test_a_delayed_link_back_is_not_on_the_undelayed_contact_surface():
    """Agent 1 reads agent 0 undelayed, agent 0 reads agent 1 half a second late.  They meet at
    t = 0.5 (x = 0.5); agent 0 still sees 1's old value, x_1(t - 0.5) = 1.5 - t > x_0, so it
    keeps moving up at its full gain 1, and agent 1 slides with it (equivalent control) until
    agent 0 meets its delayed signal at t = 0.75.  (The two links are not one surface
    x_0 = x_1: the simulator once averaged them and moved both at 1/2.)"""
    seq = SwitchingSequence([[[1, 1], [1, 1]]], 10.0, delay=[[0.0, 0.5], [0.0, 0.0]])
    tr = simulate_event_driven(seq, [0.0, 1.0], fixed([[0, 1.0], [1.0, 0]]), horizon=0.75)
    np.testing.assert_allclose(tr.at([0.5, 0.6, 0.75])[:, :, 0], [[0.5] * 2, [0.6] * 2, [0.75] * 2])


def test_a_pair_sliding_at_the_maximum_does_not_rise_near_consensus():
    # seed 7100 was a known defect: its pairs slid through the MILP, whose big-M tolerances
    # moved the maximum up by ~2e-8; pairs now have their closed form (contacts.pair_velocities)
    tr, _ = random_run(7100, "report")
    assert check_extremes_monotone(tr.t, tr.x).holds


@pytest.mark.parametrize("seed", [5114])
def test_a_sliding_group_with_gains_from_1e_10_to_1_does_not_rise_near_consensus(seed):
    # its gains run from 1e-10 to 1: a MILP within absolute tolerances moved two agents at
    # 2.4e-7 where their own gains allow 1e-9; the settled velocities stay in every agent's
    # own interval
    tr, _ = random_run(seed, "report")
    assert check_extremes_monotone(tr.t, tr.x).holds
