"""The sliding convention for small trees of undelayed surfaces in floats against the same route
in numpy (the group moving as one, the enumeration of sign patterns, the settling), and its
closed-form linear solves against numpy's."""

import contextlib
import itertools

import numpy as np
import pytest

from optcoord.consensus import contacts
from optcoord.consensus.contact_patterns import (
    enumerated_velocities,
    every_pattern,
    pattern_system,
    plausible,
)
from optcoord.consensus.contact_settling import settle_together, settle_values
from optcoord.consensus.contact_surface import Contact
from optcoord.consensus.contact_trees import (
    _MAX_COND,
    _Singular,
    _solve_small,
    _Tree,
    is_small_tree,
    tree_velocities,
)
from tests.test_contact_shortcuts import connected_group


@contextlib.contextmanager
def numpy_route():
    """contact_velocities without the float route for trees, inside the block."""
    saved = contacts._TREES
    contacts._TREES = False
    try:
        yield
    finally:
        contacts._TREES = saved


def random_tree(seed):
    """A tree of 3 or 4 agents (one-way and two-way surfaces), constant terms on a coarse grid
    so that ties and exact slides occur, at a scale from 1e-12 to 1e6."""
    rng = np.random.default_rng(seed)
    m = int(rng.integers(3, 5))
    scale = [1.0, 1e-6, 1e6, 1e-12][seed % 4]
    group = [
        Contact(c.agent, c.other, c.gain * scale, c.gain_back * scale)
        for c in connected_group(rng, m, 0)
    ]
    external = np.round(rng.uniform(-2, 2, m), int(rng.integers(1, 3))) * scale
    return external, group, scale


def test_trees_in_floats_are_the_route_in_numpy():
    # 2,000 trees: every answer the float route gives is the numpy route's to rounding of the
    # group's scale (measured: at most 4.4e-16 of it), and it answers nearly all of them
    handed_back = 0
    for seed in range(2000):
        external, group, scale = random_tree(seed)
        assert is_small_tree(external.size, group)
        got = tree_velocities(external.tolist(), group)
        if got is None:
            handed_back += 1  # 88 measured: singular or tied patterns
            assert handed_back <= 100, f"tree {seed}: more than 5% handed back"
            continue
        with numpy_route():
            want = contacts.contact_velocities(external, group)
        np.testing.assert_allclose(got, want, rtol=0, atol=4e-15 * scale)


def test_contact_velocities_takes_the_float_route_for_a_tree(monkeypatch):
    # the answer is the float route's, and it was asked (an equal answer could come from the
    # route in numpy as well)
    external, group, _ = random_tree(7)
    found = tree_velocities(external.tolist(), group)
    assert found is not None
    asked = []

    def spy(e, g):
        asked.append(len(g))
        return tree_velocities(e, g)

    monkeypatch.setattr(contacts, "tree_velocities", spy)
    np.testing.assert_array_equal(contacts.contact_velocities(external, group), found)
    assert asked == [len(group)]
    with numpy_route():
        contacts.contact_velocities(external, group)
    assert asked == [len(group)]  # switched off, it is not asked


def test_a_tree_whose_pattern_is_not_determined_is_handed_back():
    # agent 0 hears 1 and 2, neither hears it, and 1 and 2 have the same constant term: the
    # whole group may move as one, but the two sliding values are not determined (a singular
    # system), so the general route (its least-motion LP) decides
    group = [Contact(0, 1, 0.4, 0.0), Contact(0, 2, 0.3, 0.0)]
    external = np.array([0.0, 0.5, 0.5])
    assert tree_velocities(external.tolist(), group) is None
    v = contacts.contact_velocities(external, group)
    np.testing.assert_allclose(v, [0.5, 0.5, 0.5], rtol=0, atol=1e-12)


def test_only_small_undelayed_trees_take_the_float_route():
    chain = [Contact(0, 1, 0.5, 0.5), Contact(1, 2, 0.5, 0.0)]
    assert is_small_tree(3, chain)
    assert is_small_tree(3, [Contact(1, 0, 0.5, 0.5), Contact(2, 0, 0.5, 0.0)])  # a star on 0
    assert not is_small_tree(2, chain[:1])  # a pair has its own closed form
    assert not is_small_tree(3, [*chain, Contact(0, 2, 0.2, 0.2)])  # a cycle
    assert not is_small_tree(3, [chain[0], Contact(1, -1, 0.5, slope=0.1)])  # a delayed signal
    five = [Contact(a, a + 1, 0.5, 0.5) for a in range(4)]
    assert not is_small_tree(5, five)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_small_solves_match_numpy_and_refuse_what_numpy_calls_singular(k):
    rng = np.random.default_rng(k)
    solved = 0
    for trial in range(600):
        a = rng.normal(size=(k, k))
        if trial % 3 == 1:  # nearly singular: a row close to a multiple of another
            a[-1] = a[0] * 2.0 + rng.normal(size=k) * 10.0 ** -rng.uniform(8, 16)
        if trial % 3 == 2:
            a[:, 0] = 0.0 if k > 1 else a[:, 0]
        b = rng.normal(size=k)
        cond = np.linalg.cond(a)
        try:
            x = _solve_small(a.tolist(), b.tolist())
        except _Singular:
            assert cond > _MAX_COND / (1.0 + 1e-6)  # refused: numpy's condition is above it
            continue
        solved += 1
        assert cond <= _MAX_COND * (1.0 + 1e-6)
        # closed forms lose accuracy with the condition, as an LU solve's answer does
        want = np.linalg.solve(a, b)
        scale = 1e-14 * cond * max(1.0, float(np.abs(want).max()))
        np.testing.assert_allclose(x, want, rtol=0, atol=scale)
    assert solved >= (600 if k == 1 else 200)  # the well-conditioned, some nearly singular


def scaled_tree(seed):
    """A random tree as contact_velocities hands it to both routes: divided by a power of two
    near its largest number, with constant terms moved by a few times 1e-12 of its size, so
    that rates and interval ends fall on either side of the routes' tolerances."""
    external, group, _ = random_tree(seed)
    rng = np.random.default_rng(10_000 + seed)
    magnitude = max(float(np.abs(external).max()), max(max(c.gain, c.gain_back) for c in group))
    unit = 2.0 ** np.ceil(np.log2(magnitude))
    group = [Contact(c.agent, c.other, c.gain / unit, c.gain_back / unit) for c in group]
    size = 4.0 * (1.0 + sum(c.gain + c.gain_back for c in group)) + 1.0
    shift = rng.uniform(-3.0, 3.0, external.size) * (seed % 2)
    return external / unit + shift * 1e-12 * size, group, size


def test_the_group_moving_as_one_is_contacts_together():
    compared = 0
    for seed in range(600):
        external, group, _ = scaled_tree(seed)
        tree = _Tree(external.tolist(), group, 1.0)
        try:
            mine = tree.together()
        except _Singular:
            continue  # the general route's least-motion LP decides
        want = contacts._together(external, group)
        assert (mine is None) == (want is None), seed
        if mine is not None:
            compared += 1
            np.testing.assert_allclose(mine, want, rtol=0, atol=1e-15)
    assert compared >= 50  # 65 measured: the rest cannot move as one


def test_the_prune_is_contact_patterns_plausible():
    for seed in range(600):
        external, group, size = scaled_tree(seed)
        tree = _Tree(external.tolist(), group, 1.0)
        every = every_pattern(len(group))
        want = plausible(external, group, every)
        centre = external + every.astype(np.float64) @ pattern_system(external, group)[0].T
        for row, keep, want_base in zip(every.tolist(), want.tolist(), centre, strict=True):
            sliding = tuple(c for c in range(len(row)) if row[c] == 0)
            separating = tuple(c for c in range(len(row)) if row[c] != 0)
            base = tree._plausible_base(tuple(row), separating, tree._reach(sliding))
            assert (base is not None) == keep, (seed, row)
            if base is not None:  # e + G s, to the rounding of its two or three terms
                np.testing.assert_allclose(base, want_base, rtol=0, atol=4e-16 * size)


def test_every_plausible_pattern_is_a_candidate():
    # the contact-by-contact test only skips patterns the prune rules out, near ties included
    # (the shifted trees), and it does skip: most patterns of most trees
    skipped = kept = 0
    for seed in range(600):
        external, group, _ = scaled_tree(seed)
        tree = _Tree(external.tolist(), group, 1.0)
        every = every_pattern(len(group))
        want = plausible(external, group, every)
        candidates = tree._candidates()
        for row, keep in zip(every.tolist(), want.tolist(), strict=True):
            if keep:
                assert tuple(row) in candidates, (seed, row)
        skipped += len(every) - len(candidates)
        kept += len(candidates)
    assert skipped > kept


def widened(tree, c, side, a):
    """Agent a's Filippov interval with contact c at ``side`` and every other contact of a at
    its largest effect either way (the reference of ``_Tree._candidates``)."""
    own = sum(k for b, k in tree.g[c] if b == a)
    rest = sum(abs(k) for j, col in enumerate(tree.g) if j != c for b, k in col if b == a)
    centre, reach = tree.e[a] + own * side, rest + (abs(own) if side == 0 else 0.0)
    return centre - reach, centre + reach


def test_the_candidates_are_the_patterns_the_widened_intervals_keep():
    # the widened intervals hold every pattern's own (computed as contact_patterns.plausible
    # computes them), and the candidates are exactly the sides whose widened intervals pass
    # the prune's test with twice its rounding
    for seed in range(600):
        external, group, _ = scaled_tree(seed)
        if seed % 4 >= 2:  # each surface from its other side: agents are "other" several times
            group = [Contact(c.other, c.agent, c.gain_back, c.gain) for c in group]
        tree = _Tree(external.tolist(), group, 1.0)
        every = every_pattern(len(group))
        g = pattern_system(external, group)[0]
        centre = external + every.astype(np.float64) @ g.T
        reach = (every == 0).astype(np.float64) @ np.abs(g).T
        sides = []
        for c, (agent, other) in enumerate(tree.ends):
            for row, mid, half in zip(every, centre, reach, strict=True):
                for a in (agent, other):
                    low, high = widened(tree, c, int(row[c]), a)
                    assert low - 1e-15 <= mid[a] - half[a] and mid[a] + half[a] <= high + 1e-15
            kept = []
            for side in (1, -1, 0):
                near, far = widened(tree, c, side, agent), widened(tree, c, side, other)
                slack = 2.0 * tree.rounding
                if side > 0:
                    ok = far[1] >= near[0] - slack
                elif side < 0:
                    ok = far[0] <= near[1] + slack
                else:
                    ok = max(near[0], far[0]) <= min(near[1], far[1]) + slack
                kept += [side] if ok else []
            sides.append(kept)
        assert tree._candidates() == set(itertools.product(*sides)), seed


def test_a_tree_scaled_by_a_power_of_two_moves_at_that_multiple_exactly():
    # the route divides the group by a power of two near its largest number: exact, so the
    # answers of a tree and of the same tree times 2**k are each other's times 2**k bit for bit
    for seed in range(200):
        external, group, _ = random_tree(seed)
        first = tree_velocities(external.tolist(), group)
        for k in (-40, -3, 5, 33):
            factor = 2.0**k
            scaled = [
                Contact(c.agent, c.other, c.gain * factor, c.gain_back * factor) for c in group
            ]
            again = tree_velocities((external * factor).tolist(), scaled)
            if first is None:
                assert again is None, (seed, k)
            else:
                assert again == [v * factor for v in first], (seed, k)


def test_the_enumeration_is_contact_patterns_enumeration():
    # the numpy enumeration at the tolerance contact_velocities gives it: 1e-12 of
    # 4 (1 + the group's gains) + 1, in the units of the scaled group
    answered = 0
    for seed in range(600):
        external, group, size = scaled_tree(seed)
        tree = _Tree(external.tolist(), group, 1.0)
        for apart in (False, True):
            mine = tree.enumerated(apart=apart)
            want = enumerated_velocities(external, group, 1e-12 * size, apart=apart)
            assert (mine is None) == (want is None), (seed, apart)
            if mine is not None:
                answered += 1
                assert mine[1] == tuple(want[1].tolist()), (seed, apart)
                np.testing.assert_allclose(mine[0], want[0], rtol=0, atol=1e-15)
    assert answered >= 600


def test_two_consistent_answers_are_handed_back():
    # never seen for undelayed groups (none in 200,000 grid-valued trees and triangles), so
    # made here: a tree whose patterns all solve to answers that differ
    class TwoAnswers(_Tree):
        def _solve(self, base, sliding, separating, sign):
            return [float(len(sliding))] * len(self.e)

    group = [Contact(0, 1, 0.5, 0.5), Contact(1, 2, 0.5, 0.5)]
    external = [-0.5, 0.0, 0.5]  # four patterns are plausible: (1, 1), (1, 0), (0, 1), (0, 0)
    assert TwoAnswers(external, group, 1.0).enumerated(apart=False) is None

    class SecondDiffers(_Tree):  # only the second consistent pattern's answer differs
        def _solve(self, base, sliding, separating, sign):
            return [1.0 if sign == (1, 0) else 0.0] * len(self.e)

    assert SecondDiffers(external, group, 1.0).enumerated(apart=False) is None

    class SameAnswers(_Tree):  # within the tolerance of each other: the last is the answer
        def _solve(self, base, sliding, separating, sign):
            return [0.25 + 1e-3 * self.tolerance * len(sliding)] * len(self.e)

    found = SameAnswers(external, group, 1.0).enumerated(apart=False)
    assert found is not None and found[1] == (0, 0)


def test_a_tree_that_moves_as_one_is_not_enumerated(monkeypatch):
    external, group = np.array([0.1, 0.2, 0.3]), [Contact(0, 1, 0.5, 0.5), Contact(1, 2, 0.5, 0.5)]

    def refuse(self, *, apart):
        raise AssertionError("enumerated a group that moves as one")

    monkeypatch.setattr(_Tree, "enumerated", refuse)
    v = tree_velocities(external.tolist(), group)
    with numpy_route():
        np.testing.assert_allclose(v, contacts.contact_velocities(external, group), atol=1e-15)
    np.testing.assert_allclose(v, [0.2, 0.2, 0.2], rtol=0, atol=1e-15)  # the gains' mean


def test_a_tree_with_nothing_moving_it_stays():
    group = [Contact(0, 1, 0.0, 0.0), Contact(1, 2, 0.0, 0.0)]
    assert tree_velocities([0.0, 0.0, 0.0], group) == [0.0, 0.0, 0.0]


def test_small_solves_at_their_edges():
    with pytest.raises(_Singular):
        _solve_small([[0.0]], [1.0])
    assert _solve_small([[1.0]], [3.0]) == [3.0]
    assert _solve_small([[1.0, 0.0], [0.0, 1.0]], [2.0, 3.0]) == [2.0, 3.0]  # det 1
    rng = np.random.default_rng(5)
    for k in (2, 3):
        for cond in (3e11, 9e11, 1.1e12, 3e12):
            u, _ = np.linalg.qr(rng.normal(size=(k, k)))
            w, _ = np.linalg.qr(rng.normal(size=(k, k)))
            a = u @ np.diag(np.geomspace(1.0, 1.0 / cond, k)) @ w.T  # numpy's cond: ``cond``
            refused = cond > _MAX_COND
            try:
                _solve_small(a.tolist(), [1.0] * k)
            except _Singular:
                assert refused, (k, cond)
            else:
                assert not refused, (k, cond)


def test_small_tree_velocities_is_contact_velocities_in_floats():
    # the crossing loop's entry: the same route, bit for bit, without the arrays
    handed_back = 0
    for seed in range(300):
        external, group, _ = random_tree(seed)
        got = contacts.small_tree_velocities(external.tolist(), group)
        if got is None:
            handed_back += 1
            continue
        assert got == contacts.contact_velocities(external, group).tolist(), seed
    assert handed_back <= 15
    chain = [Contact(0, 1, 0.5, 0.5), Contact(1, 2, 0.5, 0.0)]
    assert contacts.small_tree_velocities([0.3, 0.3, 0.3], chain) == [0.3, 0.3, 0.3]  # kept
    with numpy_route():
        assert contacts.small_tree_velocities([0.1, 0.2, 0.3], chain) is None


def test_a_group_settled_together_is_settle_values_with_every_contact_sliding():
    # bit for bit, on connected groups with and without cycles, guesses near and far from the
    # answer (clipped into the members' intervals, or no common velocity: None)
    rng = np.random.default_rng(5)
    settled = refused = 0
    for seed in range(400):
        m = int(rng.integers(2, 6))
        group = connected_group(rng, m, int(rng.integers(0, 2)))
        external = np.round(rng.uniform(-2, 2, m), 2) * [1.0, 1e-9, 1e6][seed % 3]
        guesses = (external.mean() + rng.normal(0, 0.5, m) * np.abs(external).max()).tolist()
        want = settle_values(external.tolist(), group, [0] * len(group), guesses)
        got = settle_together(external.tolist(), group, guesses)
        assert got == want, seed
        settled += want is not None
        refused += want is None
    assert settled >= 100 and refused >= 100  # 158 and 242 measured
    # at the edge: one agent moved so that its interval misses another's by a fraction of the
    # forgiveness 1e-12 of their sizes (forgiven, the answer clipped in the order of the
    # members' sizes) or by more (no answer)
    edges = {True: 0, False: 0}
    for seed in range(400):
        m = int(rng.integers(2, 6))
        group = connected_group(rng, m, int(rng.integers(0, 2)))
        external = np.round(rng.uniform(-2, 2, m), 2) * [1.0, 1e-9, 1e6][seed % 3]
        reach, size = np.zeros(m), np.abs(external)
        for con in group:
            reach[con.agent] += con.gain
            reach[con.other] += con.gain_back
            size[con.agent] += con.gain
            size[con.other] += con.gain_back
        top = int(np.argmin(external + reach))
        low = int(rng.choice([a for a in range(m) if a != top]))
        fraction = [0.5, 1.5][seed % 2]
        margin = fraction * 1e-12 * (size[top] + size[low] + abs(external[top]) + reach[top])
        external[low] = external[top] + reach[top] + reach[low] + margin
        guesses = (external.mean() + rng.normal(0, 0.5, m) * np.abs(external).max()).tolist()
        want = settle_values(external.tolist(), group, [0] * len(group), guesses)
        assert settle_together(external.tolist(), group, guesses) == want, seed
        edges[want is not None] += 1
    assert edges[True] >= 100 and edges[False] >= 100
