"""The sliding convention for small trees of undelayed surfaces in floats against the same route
in numpy (the group moving as one, the enumeration of sign patterns, the settling), and its
closed-form linear solves against numpy's."""

import contextlib

import numpy as np
import pytest

from optcoord.consensus import contacts
from optcoord.consensus.contact_surface import Contact
from optcoord.consensus.contact_trees import (
    _MAX_COND,
    _Singular,
    _solve_small,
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
    answered = 0
    for seed in range(2000):
        external, group, scale = random_tree(seed)
        assert is_small_tree(external.size, group)
        got = tree_velocities(external, group)
        with numpy_route():
            want = contacts.contact_velocities(external, group)
        if got is None:
            continue
        answered += 1
        np.testing.assert_allclose(got, want, rtol=0, atol=4e-15 * scale)
    assert answered >= 1900  # 95.6% measured: the rest are singular or tied patterns


def test_contact_velocities_takes_the_float_route_for_a_tree():
    external, group, _ = random_tree(7)
    found = tree_velocities(external, group)
    assert found is not None
    np.testing.assert_array_equal(contacts.contact_velocities(external, group), found)


def test_a_tree_whose_pattern_is_not_determined_is_handed_back():
    # agent 0 hears 1 and 2, neither hears it, and 1 and 2 have the same constant term: the
    # whole group may move as one, but the two sliding values are not determined (a singular
    # system), so the general route (its least-motion LP) decides
    group = [Contact(0, 1, 0.4, 0.0), Contact(0, 2, 0.3, 0.0)]
    external = np.array([0.0, 0.5, 0.5])
    assert tree_velocities(external, group) is None
    v = contacts.contact_velocities(external, group)
    np.testing.assert_allclose(v, [0.5, 0.5, 0.5], rtol=0, atol=1e-12)


def test_only_small_undelayed_trees_take_the_float_route():
    chain = [Contact(0, 1, 0.5, 0.5), Contact(1, 2, 0.5, 0.0)]
    assert is_small_tree(3, chain)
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
            # refused: numpy's 2-norm condition is above the bound, or (three unknowns, by the
            # Frobenius norm, at most 3 times the 2-norm's) within a factor 3 of it
            assert cond > _MAX_COND / (3.0 if k == 3 else 1.0 + 1e-6)
            continue
        solved += 1
        assert cond <= _MAX_COND * (1.0 + 1e-6)
        # closed forms lose accuracy with the condition, as an LU solve's answer does
        want = np.linalg.solve(a, b)
        scale = 1e-14 * cond * max(1.0, float(np.abs(want).max()))
        np.testing.assert_allclose(x, want, rtol=0, atol=scale)
    assert solved >= (600 if k == 1 else 200)  # the well-conditioned, some nearly singular
