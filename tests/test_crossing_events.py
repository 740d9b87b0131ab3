"""The event loop by per-link crossing times (intervals without delays) against the evaluation
of every link at every event, and the float forms it uses against their array forms."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from optcoord.consensus import crossing_events, simulation
from optcoord.consensus.contact_patterns import every_pattern, pattern_answers
from optcoord.consensus.contact_surface import Contact
from optcoord.consensus.contacts import pair_velocities, pair_velocity
from optcoord.consensus.gains import GainSettings, GainSynthesizer
from optcoord.consensus.held_gains import held_links
from optcoord.consensus.trajectory import SignalHistory
from optcoord.model.network import SwitchingSequence
from tests.test_simulate import fixed


def random_case(seed: int, largest: int = 25):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, largest + 1))
    density = rng.uniform(0.1, 0.5)
    mats = []
    for _ in range(int(rng.integers(1, 4))):
        m = (rng.random((n, n)) < density).astype(int)
        np.fill_diagonal(m, 1)
        mats.append(m)
    seq = SwitchingSequence(mats, float(rng.uniform(0.05, 0.3)), periodic=True)
    x0 = np.round(rng.normal(size=(n, int(rng.integers(1, 3)))), int(rng.integers(1, 4)))
    return seq, x0, float(rng.uniform(0.5, 2.0))


def both_ways(monkeypatch, seq, x0, horizon, objective):
    def run():
        rule = GainSynthesizer(seq, settings=GainSettings(objective=objective))
        return simulation.simulate_event_driven(seq, x0, rule, horizon=horizon)

    by_crossings = run()
    monkeypatch.setattr(simulation, "_BY_CROSSINGS", False)
    every_link = run()
    monkeypatch.setattr(simulation, "_BY_CROSSINGS", True)
    return by_crossings, every_link


def assert_same_run(a, b, x0):
    assert a.status == b.status == "completed"
    grid = np.linspace(a.t[0], a.horizon, 4001)
    scale = 1.0 + float(np.abs(x0).max())
    # rounding only: the two loops find the same events, their times from different instants
    assert np.abs(a.at(grid) - b.at(grid)).max() <= 1e-12 * scale
    assert np.abs(a.x[-1] - b.x[-1]).max() <= 1e-12 * scale
    assert abs(a.events - b.events) <= max(2, a.events // 100)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["standard", "balanced", "report"]))
def test_every_event_is_the_evaluation_of_every_link_at_that_state(seed, objective):
    # lockstep: at the crossing loop's every event, the simulator's evaluation of every link
    # (its contacts, constant terms and groups from scratch) at the same state, and its next event
    seen = []
    start, event = crossing_events._Crossings.__init__, crossing_events._Crossings.event

    def compare(loop, links, t):
        tol = loop.tol  # the interval's (above the current positions' as the states converge)
        hist = SignalHistory(t, loop.x)
        v, _, data = simulation._velocities(loop.x, links, hist, t, tol)
        assert set(np.flatnonzero(data["touching"]).tolist()) == loop.held
        assert np.abs(v - loop.v).max() <= 1e-12 * (1.0 + float(np.abs(v).max()))
        assert loop.v_l == loop.v.tolist()
        # the next event: the same crossing, to the contact tolerance (the loop's time was found
        # from an earlier state, so it differs by rounding of the gap over the closing rate)
        rate = v[links.send] - v[links.recv]
        closing = (data["gap"] * rate < 0) & ~data["touching"]
        mine = float(loop.cross.min(initial=np.inf))
        if not closing.any():
            assert mine == np.inf
        else:
            when = t - data["gap"][closing] / rate[closing]
            first = int(np.argmin(when))
            assert abs(mine - when[first]) * abs(rate[closing][first]) <= tol
        seen.append(t)

    def starting(loop, x, index, t):
        start(loop, x, index, t)
        loop.links_seen = index.links
        compare(loop, index.links, t)

    def at_event(loop, t):
        changed = event(loop, t)
        compare(loop, loop.links_seen, t)
        return changed

    seq, x0, horizon = random_case(seed)
    with pytest.MonkeyPatch.context() as monkeypatch:
        monkeypatch.setattr(crossing_events._Crossings, "__init__", starting)
        monkeypatch.setattr(crossing_events._Crossings, "event", at_event)
        rule = GainSynthesizer(seq, settings=GainSettings(objective=objective))
        tr = simulation.simulate_event_driven(seq, x0, rule, horizon=horizon)
    assert tr.status == "completed" and len(seen) >= tr.events


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_crossing_times_give_the_run_of_every_link_evaluated_at_every_event(seed):
    # whole runs under the standard gains (fixed by the topology: a difference of rounding in
    # the state cannot change them); measured on 300 seeds: all within 1e-12 of the scale.
    # Under gains chosen from the state a rounding difference can change the gains (a linear
    # program's optimal vertex) and the runs part: the lockstep test above covers those.
    with pytest.MonkeyPatch.context() as monkeypatch:
        seq, x0, horizon = random_case(seed)
        assert_same_run(*both_ways(monkeypatch, seq, x0, horizon, "standard"), x0)


def test_a_large_sparse_network_is_the_same_run(monkeypatch):
    rng = np.random.default_rng(0)  # the simulation benchmark's 200-agent network, over 0.3 s
    mats = []
    for _ in range(5):
        m = (rng.random((200, 200)) < 0.02).astype(int)
        np.fill_diagonal(m, 1)
        mats.append(m)
    seq = SwitchingSequence(mats, 0.1, periodic=True)
    x0 = rng.normal(size=200)
    a, b = both_ways(monkeypatch, seq, x0, 0.3, "standard")
    assert a.events > 10 * a.switch_times.size  # contacts, not only the intervals' ends
    assert_same_run(a, b, x0)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_the_link_index_against_the_dense_gains(seed):
    """Each link's ends, its gain back on its surface, the links of each receiver and of each
    sender, read off a dense gain matrix (no delays: every surface is shared)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 30))
    alpha = np.where(rng.random((n, n)) < rng.uniform(0.05, 0.9), rng.uniform(0.1, 2.0, (n, n)), 0)
    np.fill_diagonal(alpha, 0.0)
    seq = SwitchingSequence([np.ones((n, n), dtype=int)], 1.0)
    rows, cols = np.nonzero(alpha)
    shuffled = rng.permutation(rows.size)
    links = held_links(rows[shuffled], cols[shuffled], alpha[rows, cols][shuffled], seq)
    index = crossing_events.link_index(links)
    assert sorted(zip(index.recv_l, index.send_l, strict=True)) == sorted(
        zip(rows.tolist(), cols.tolist(), strict=True)
    )
    for c, (r, s) in enumerate(zip(index.recv_l, index.send_l, strict=True)):
        assert index.gain_l[c] == alpha[r, s]
        assert index.back(c) == alpha[s, r]
    for a in range(n):
        mine = list(range(index.rows[a], index.rows[a + 1]))
        assert [index.send_l[c] for c in mine] == sorted(np.flatnonzero(alpha[a]).tolist())
        sent = index.by_sender[index.senders[a] : index.senders[a + 1]]
        assert sent == sorted(sent)  # stably: in link order
        assert [index.recv_l[c] for c in sent] == np.flatnonzero(alpha[:, a]).tolist()


def test_link_indexes_are_built_once_per_distinct_set_of_links():
    rng = np.random.default_rng(3)
    seq = SwitchingSequence([np.ones((6, 6), dtype=int)], 1.0)
    rows, cols = np.nonzero(~np.eye(6, dtype=bool))

    def links(gains):
        return held_links(rows, cols, np.asarray(gains, dtype=float), seq)

    first, second = rng.uniform(0.1, 1.0, rows.size), rng.uniform(0.1, 1.0, rows.size)
    moved = first[::-1].copy()  # the same gains on other links
    indexes = crossing_events.LinkIndexes(size=2)
    a = indexes.of(links(first))
    assert indexes.of(links(first.copy())) is a  # equal links, built once
    b = indexes.of(links(moved))
    assert b is not a and b.gain_l == moved.tolist()
    assert indexes.of(links(first)) is a and indexes.of(links(moved)) is b
    c = indexes.of(links(second))  # a third set: the oldest (a) is forgotten
    assert indexes.of(links(second)) is c and indexes.of(links(moved)) is b
    assert indexes.of(links(first)) is not a
    fewer = held_links(rows[1:], cols[1:], first[1:], seq)
    assert indexes.of(fewer).recv_l == rows[1:].tolist()


def test_the_event_limit_stops_the_loop_at_its_budget():
    seq = SwitchingSequence([np.ones((4, 4), dtype=int)], 1.0)
    rule = GainSynthesizer(seq, settings=GainSettings(objective="standard"))
    x0 = [0.0, 0.1, 0.3, 0.7]
    tr = simulation.simulate_event_driven(seq, x0, rule, horizon=1.0, max_events=2)
    assert tr.status == "event_limit" and tr.events == 2 and tr.t.size == 3


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.sampled_from([0.0, 0.25, 1 / 3, 0.5, 1.0, 1e-12]), min_size=2, max_size=2),
    st.lists(st.floats(-2, 2, allow_nan=False), min_size=2, max_size=2),
    st.booleans(),
)
def test_the_pair_in_floats_is_the_pair_in_arrays(gains, external, on_the_boundary):
    g, h = gains
    e_a, e_b = external
    if on_the_boundary:  # the two agents apart by exactly their gains: slide or separate
        e_b = e_a + g + h
    v_a, v_b = pair_velocity(e_a, e_b, g, h)
    if e_a == e_b:  # the constant terms keep the contact
        assert (v_a, v_b) == (e_a, e_b)
        return
    w_a, w_b = pair_velocities(np.array([e_a]), np.array([e_b]), np.array([g]), np.array([h]))
    assert (v_a, v_b) == (float(w_a[0]), float(w_b[0]))  # the same floats


def test_every_pattern_is_grouped_by_sliding_set_and_solving_a_subset_restricts_the_answers():
    for p in (1, 2, 3):
        rows = every_pattern(p)
        assert len(rows) == 3**p and len({tuple(r) for r in rows.tolist()}) == 3**p
        expected = [
            tuple(0 if slide else next(sides) for slide in mask)
            for mask in itertools.product((False, True), repeat=p)
            for sides in (iter(s) for s in itertools.product((1, -1), repeat=p - sum(mask)))
        ]
        assert [tuple(r) for r in rows.tolist()] == expected
    external = np.array([0.4, -0.2, 0.9])
    group = [Contact(0, 1, 0.5, 0.25), Contact(1, 2, 1 / 3), Contact(2, -1, 0.5, slope=0.1)]
    signs, velocities, _ = pattern_answers(external, group, 1e-12)
    assert len(signs) >= 1
    pick = every_pattern(3)[::2]  # every other pattern, still in order
    some_signs, some_velocities, _ = pattern_answers(external, group, 1e-12, pick)
    kept = {tuple(r) for r in pick.tolist()}
    inside = [i for i, s in enumerate(signs.tolist()) if tuple(s) in kept]
    np.testing.assert_array_equal(some_signs, signs[inside])
    np.testing.assert_allclose(some_velocities, velocities[inside], rtol=0, atol=1e-15)


def test_velocities_of_named_agents_record_the_kinks_of_comparing_all():
    rng = np.random.default_rng(3)
    full, named = SignalHistory(0.0, np.zeros(6)), SignalHistory(0.0, np.zeros(6))
    v = np.zeros(6)
    for k in range(1, 30):
        agents = np.unique(rng.integers(0, 6, 2))
        v = v.copy()
        v[agents] = np.round(rng.normal(size=agents.size), 1)  # sometimes unchanged
        for hist in (full, named):
            hist.append(0.1 * k, np.zeros(6))
        full.set_velocity(0.1 * k, v)
        named.set_velocity(0.1 * k, v, agents)
    ask = np.repeat(np.arange(6), 30), np.tile(np.linspace(-0.1, 3.0, 30), 6)
    np.testing.assert_array_equal(full.next_kink(*ask), named.next_kink(*ask))
    assert full.max_speed == named.max_speed > 0


def test_a_history_without_delayed_readers_records_no_velocities():
    hist = SignalHistory(0.0, np.zeros(2), delayed_readers=False)
    hist.append(1.0, np.array([1.0, -2.0]))
    hist.set_velocity(1.0, np.array([5.0, 5.0]))
    assert np.isinf(hist.next_kink(np.array([0, 1]), np.array([0.0, 0.5]))).all()
    value, slope, _ = hist.signal(np.array([0, 1]), np.array([0.5, 0.5]))
    np.testing.assert_allclose(slope, [1.0, -2.0])  # from the samples, not the unset velocity
    np.testing.assert_allclose(value, [0.5, -1.0])


@pytest.mark.parametrize(
    ("x_follower", "gain", "t0"),
    [(-3.3333333e7, 3333.3, 0.0), (-0.7654321, 3.3e6, 12345.678)],
    ids=["positions-of-1e7", "a-crossing-below-the-resolution-of-time"],
)
def test_a_follower_that_meets_its_leader_stays_with_it_at_large_numbers(x_follower, gain, t0):
    # closed form: the follower closes at its gain, meets the still leader at t0 + |x| / gain
    # and stays.  At these numbers the meeting misses the tolerance of the current positions:
    # a position summed from 3.3e7 carries 4e-9, and a crossing at t = 12345.7 rounds its time
    # by 1.8e-12, 6e-6 of gap at a rate of 3.3e6 (the evaluation of every link at every event
    # then leaves and meets the leader at every event, until the event limit)
    seq = SwitchingSequence([[[1, 0], [1, 1]]], 10.0, t0=t0)
    rule = fixed([[0, 0], [gain, 0]])
    meet = abs(x_follower) / gain
    tr = simulation.simulate_event_driven(
        seq, [0.0, x_follower], rule, horizon=t0 + 3 * meet, max_events=100
    )
    assert tr.status == "completed" and tr.events == 2
    assert abs(tr.t[1] - (t0 + meet)) <= 8 * np.finfo(float).eps * (t0 + meet)
    rounding = 1e-12 * abs(x_follower) + gain * 8 * np.finfo(float).eps * (t0 + meet)
    assert np.abs(tr.x[-1, 1, 0]) <= rounding  # at the leader, to the rounding of its numbers


@pytest.mark.parametrize("scale", [0.0, 1.0, 1e6])
def test_a_contact_at_the_intervals_start_is_a_gap_within_1e_12_of_its_scale(scale):
    # the tolerance 1e-12 (1 + max |x|) of the states at the start, met on either side by a
    # fifth of itself and (at 0, where the gap is exact) at itself: within or at it, the contact
    # is held from the start (no crossing time); beyond, it is a gap that closes
    seq = SwitchingSequence([np.ones((3, 3), dtype=int)], 1.0)
    rows, cols = np.nonzero(~np.eye(3, dtype=bool))
    index = crossing_events.link_index(held_links(rows, cols, np.full(rows.size, 0.5), seq))
    tol = 1e-12 * (1.0 + (2.0 * scale + 0.25))  # max |x|: the third agent's
    for factor, held in ((0.8, True), (1.2, False)) + (((1.0, True),) if scale == 0 else ()):
        x = np.array([scale, scale + factor * tol, -2.0 * scale - 0.25])
        loop = crossing_events._Crossings(x, index, 0.0)
        pair = [c for c in range(rows.size) if {rows[c], cols[c]} == {0, 1}]
        assert all((c in loop.held) == held for c in pair), (scale, factor)
        assert all((loop.cross[c] == np.inf) == held for c in pair)


def test_links_that_enter_at_the_instant_of_the_first_crossing_are_met_at_that_event():
    # two pairs closing at once, at gains so large that tol / rate rounds away: every link's
    # entering time is its crossing time, and both contacts are made at one event
    seq = SwitchingSequence([np.kron(np.eye(2, dtype=int), np.ones((2, 2), dtype=int))], 1.0)
    rows, cols = np.nonzero(np.kron(np.eye(2), np.ones((2, 2))) - np.eye(4))
    index = crossing_events.link_index(held_links(rows, cols, np.full(rows.size, 1e9), seq))
    x = np.array([0.0, 1.0, 5.0, 6.0])
    hist = SignalHistory(1.0, x, delayed_readers=False)
    loop = crossing_events._Crossings(x, index, 1.0)  # at t = 1: times resolved to 2.2e-16
    assert np.array_equal(loop.enter, loop.cross)  # tol / rate = 3.5e-21 rounds away
    t = loop.next_crossing()
    assert t == 1.0 + 0.5 / 1e9 and loop.cross.tolist().count(t) == 4
    hist.step(loop.x, loop.v, 1.0, t, 2.0)
    loop.x = hist.x[-1].copy()
    loop.event(t)
    assert len(loop.held) == 4 and np.all(loop.enter == np.inf)  # both pairs, one event
