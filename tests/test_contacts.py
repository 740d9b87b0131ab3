"""The closed forms of the sliding convention against its general MILP + LP route."""

import contextlib
import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from optcoord.consensus import contact_groups, contacts
from optcoord.consensus.contact_surface import Contact
from optcoord.consensus.contacts import contact_velocities


def general_route(external: np.ndarray, group: list[Contact]) -> np.ndarray:
    """What contact_velocities computes for a group the enumeration does not answer: HiGHS's
    MILP (least separation), then the LP polish (least motion), as HiGHS returns them."""
    scale = float(np.abs(external).max()) + sum(c.gain + c.gain_back for c in group)
    v, structure = contacts._solve(external, group, 4.0 * scale + 1.0)
    polished = contacts._polish(external, group, structure)
    return v if polished is None else polished


values = st.floats(-3.0, 3.0, allow_nan=False).map(lambda v: round(v, 3))
gains = st.floats(0.0, 2.0, allow_nan=False).map(lambda v: round(v, 3))


@settings(max_examples=300, deadline=None)
@given(values, values, gains, gains, st.booleans())
def test_a_pair_on_one_surface_matches_the_milp(e_a, e_b, g, h, swap):
    external = np.array([e_a, e_b])
    pair = Contact(1, 0, g, h) if swap else Contact(0, 1, g, h)
    got = contact_velocities(external, [pair])
    np.testing.assert_allclose(got, general_route(external, [pair]), rtol=0, atol=1e-8)
    if abs(got[1] - got[0]) > 1e-12:  # apart: each agent feels the other's sign, +-its gain
        assert abs(e_b - e_a) > g + h - 1e-12
    else:
        assert got[0] == got[1]  # together: exactly one velocity, not two close ones


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 12))
def test_few_contacts_are_grouped_as_the_array_path_groups_them(seed, p):
    # the Python grouping for a few contacts (the usual event) against the csgraph one
    rng = np.random.default_rng(seed)
    n = 8
    recv, send = rng.integers(0, n, p), rng.integers(0, n, p)
    send = np.where(send == recv, (send + 1) % n, send)
    delayed = rng.random(p) < 0.3
    gains, slope = rng.uniform(0.1, 1.0, p), np.where(delayed, rng.uniform(-1, 1, p), 0.0)
    alpha = np.zeros((n, n))
    alpha[recv[~delayed], send[~delayed]] = gains[~delayed]
    external = np.round(rng.uniform(-2, 2, n), 2)

    def gain_of(rows, cols):
        return alpha[rows, cols]

    few, many = np.full(n, np.nan), np.full(n, np.nan)
    contact_groups.group_velocities(few, external, recv, send, gains, delayed, slope, gain_of, {})
    saved = contact_groups._FEW_CONTACTS
    contact_groups._FEW_CONTACTS = -1
    try:
        contact_groups.group_velocities(
            many, external, recv, send, gains, delayed, slope, gain_of, {}
        )
    finally:
        contact_groups._FEW_CONTACTS = saved
    np.testing.assert_array_equal(np.isnan(few), np.isnan(many))  # the same agents in groups
    np.testing.assert_allclose(few, many, rtol=0, atol=1e-12)


def small_group(seed, m, p, lags):
    """2-4 agents with up to 3 contacts (chains, stars, cycles), some on delayed signals."""
    rng = np.random.default_rng(seed)
    external = np.round(rng.uniform(-2, 2, m), 2)
    group = []
    for _ in range(p):
        a = int(rng.integers(0, m))
        if lags and rng.random() < 0.4:
            slope = round(float(rng.uniform(-1, 1)), 2)
            group.append(Contact(a, -1, round(float(rng.uniform(0.1, 1.5)), 2), slope=slope))
        else:
            b = int((a + rng.integers(1, m)) % m)
            g, h = (round(float(v), 2) for v in rng.uniform(0.0, 1.5, 2))
            group.append(Contact(a, b, g, h))
    scale = float(np.abs(external).max()) + sum(c.gain + c.gain_back + abs(c.slope) for c in group)
    return external, group, 1e-9 * (4 * scale + 1)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 4), st.integers(1, 3), st.booleans())
def test_small_groups_by_their_sign_patterns_match_the_milp(seed, m, p, lags):
    # where the enumeration answers, it gives what the MILP and its polish give
    from optcoord.consensus.contact_patterns import enumerated_velocities

    external, group, tolerance = small_group(seed, m, p, lags)
    got = enumerated_velocities(external, group, tolerance)
    if got is None:  # singular or two answers: the MILP answers (contact_velocities asks it)
        return
    np.testing.assert_allclose(got[0], general_route(external, group), rtol=0, atol=1e-7)


def test_the_enumeration_answers_most_small_groups_without_the_milp():
    # it is a shortcut only if it answers: over 300 fixed groups, more than half (62% measured)
    from optcoord.consensus.contact_patterns import enumerated_velocities

    answered = 0
    for seed in range(300):
        rng = np.random.default_rng(seed)
        shape = (int(rng.integers(2, 5)), int(rng.integers(1, 4)), bool(rng.integers(0, 2)))
        external, group, tolerance = small_group(10_000 + seed, *shape)
        got = enumerated_velocities(external, group, tolerance)
        if got is not None:
            answered += 1
            np.testing.assert_allclose(got[0], general_route(external, group), rtol=0, atol=1e-7)
    assert answered > 150


@contextlib.contextmanager
def pairs_in_bulk(bulk):
    """Pairs in bulk at any number of contacts (True), or never (False), inside the block."""
    saved = contact_groups._PAIRS_IN_BULK, contact_groups._BULK_CONTACTS
    contact_groups._PAIRS_IN_BULK, contact_groups._BULK_CONTACTS = bulk, 0
    try:
        yield
    finally:
        contact_groups._PAIRS_IN_BULK, contact_groups._BULK_CONTACTS = saved


def assert_bulk_as_alone(rng, alpha, recv, send):
    """The undelayed contacts ``recv`` -> ``send`` (gains ``alpha``) at random constant terms:
    group_velocities with the pairs in bulk equals it with every group by the grouping path."""
    n, p = alpha.shape[0], recv.size
    external = np.round(rng.uniform(-2, 2, n), 2)
    data = (external, recv, send, alpha[recv, send], np.zeros(p, bool), np.zeros(p))

    def gain_of(rows, cols):
        return alpha[rows, cols]

    bulk, alone = np.full(n, np.nan), np.full(n, np.nan)
    with pairs_in_bulk(True):
        contact_groups.group_velocities(bulk, *data, gain_of, {})
    with pairs_in_bulk(False):
        contact_groups.group_velocities(alone, *data, gain_of, {})
    np.testing.assert_array_equal(np.isnan(bulk), np.isnan(alone))
    np.testing.assert_allclose(bulk, alone, rtol=0, atol=1e-15)


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 6))
def test_events_of_pairs_alone_are_solved_in_bulk_as_one_by_one(seed, count):
    # disjoint undelayed pairs (some listening both ways, some one way, some with zero gain):
    # the vectorised closed form against the grouping path that solves each pair alone
    rng = np.random.default_rng(seed)
    n = 2 * count + 2
    agents = rng.permutation(n)[: 2 * count].reshape(count, 2)
    alpha = np.zeros((n, n))
    recv, send = [], []
    for a, b in agents:
        g, h = (float(x) for x in np.round(rng.uniform(0.0, 1.0, 2) * rng.integers(0, 2, 2), 2))
        alpha[a, b], alpha[b, a] = g, h
        recv.append(a), send.append(b)
        if h > 0:
            recv.append(b), send.append(a)
    assert_bulk_as_alone(rng, alpha, np.array(recv), np.array(send))


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 5), st.integers(1, 3))
def test_pairs_beside_larger_groups_are_solved_in_bulk_as_one_by_one(seed, pairs, chains):
    # disjoint pairs and chains of three or four agents at one event: the pairs in bulk, the
    # chains by the grouping path, against every group by the grouping path
    rng = np.random.default_rng(seed)
    sizes = [2] * pairs + [int(rng.integers(3, 5)) for _ in range(chains)]
    n = sum(sizes) + 2
    order = rng.permutation(n)
    alpha = np.zeros((n, n))
    recv, send, start = [], [], 0
    for size in sizes:
        members = order[start : start + size]
        start += size
        for a, b in itertools.pairwise(members):
            g, h = (float(x) for x in np.round(rng.uniform(0.1, 1.0, 2), 2))
            alpha[a, b], alpha[b, a] = g, h
            recv += [a, b]
            send += [b, a]
    assert_bulk_as_alone(rng, alpha, np.array(recv), np.array(send))


def test_a_pair_pushed_apart_exactly_as_hard_as_it_holds_slides():
    # |e_b - e_a| = g + h: the boundary slides (the MILP's d = 0), in bulk and one by one
    alpha = np.array([[0.0, 0.5], [0.5, 0.0]])
    external = np.array([0.0, 1.0])
    for bulk in (True, False):
        with pairs_in_bulk(bulk):
            v = np.full(2, np.nan)
            contact_groups.group_velocities(
                v, external, np.array([0, 1]), np.array([1, 0]), np.array([0.5, 0.5]),
                np.zeros(2, bool), np.zeros(2), lambda r, c: alpha[r, c], {},
            )  # fmt: skip
        assert v[0] == v[1] == 0.5
