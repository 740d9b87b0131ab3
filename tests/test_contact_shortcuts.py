"""The sliding convention's shortcuts for large groups - a group its constant terms already keep,
a group moving as one, the pruned enumeration - against the MILP route and slow references, and
the HiGHS programs they pose against scipy's and brute force."""

import itertools
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from optcoord.consensus import contacts
from optcoord.consensus.contact_patterns import (
    Singular,
    pattern_answers,
    pattern_system,
    pattern_velocities,
    plausible,
)
from optcoord.consensus.contact_surface import Contact
from optcoord.consensus.contacts import contact_velocities
from optcoord.consensus.highs_programs import solve_program
from tests.test_contacts import general_route


def connected_group(rng, m, extra, lags=0):
    """A spanning tree of m agents plus ``extra`` chords, one-way and two-way surfaces with
    gains of 0.1-1.5 (two decimals), and ``lags`` contacts with delayed signals."""
    group = []
    edges = {(int(rng.integers(0, b)), b) for b in range(1, m)}
    while len(edges) < m - 1 + extra and len(edges) < m * (m - 1) // 2:
        a, b = sorted(int(v) for v in rng.choice(m, 2, replace=False))
        edges.add((a, b))
    for a, b in sorted(edges):
        g, h = (round(float(v), 2) for v in rng.uniform(0.1, 1.5, 2))
        kind = rng.integers(0, 3)  # both ways, only a hears b, only b hears a
        group.append(Contact(a, b, 0.0 if kind == 2 else g, 0.0 if kind == 1 else h))
    for _ in range(lags):
        slope = round(float(rng.uniform(-1, 1)), 2)
        group.append(Contact(int(rng.integers(0, m)), -1, round(float(rng.uniform(0.1, 1.5)), 2),
                             slope=slope))  # fmt: skip
    return group


def keys(external, group, v):
    """The convention's two levels for velocities v: total separation, then total motion."""
    _, d, q = pattern_system(external, group)
    return float(np.abs(d @ v + q).sum()), float(np.abs(v - external).sum())


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 8), st.integers(0, 8), st.booleans())
def test_a_group_its_constant_terms_keep_moves_with_them(seed, m, extra, lag):
    # every contact already kept (equal constant terms, delayed signals at that slope): v = e
    rng = np.random.default_rng(seed)
    level = round(float(rng.uniform(-2, 2)), 2)
    group = [
        Contact(c.agent, -1, c.gain, slope=level) if c.other < 0 else c
        for c in connected_group(rng, m, extra, lags=int(lag))
    ]
    external = np.full(m, level)
    got = contact_velocities(external, group)
    assert np.array_equal(got, external)
    np.testing.assert_allclose(general_route(external, group), external, rtol=0, atol=1e-8)


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(3, 8), st.integers(1, 8))
@example(318137, 4, 1)  # an agent with no gain of its own: its interval only touches the others'
def test_a_group_that_can_move_as_one_is_what_the_milp_chooses(seed, m, extra):
    # constant terms small against the gains: mostly the whole group slides together
    rng = np.random.default_rng(seed)
    group = connected_group(rng, m, extra)
    external = np.round(rng.uniform(-0.3, 0.3, m), 2)
    together = contacts._together(external, group)
    got = contact_velocities(external, group)
    milp = general_route(external, group)
    if together is None:  # the MILP's answer separates somewhere
        assert keys(external, group, milp)[0] > 1e-9
        return
    assert np.ptp(got) == 0.0  # one velocity, exactly
    separation, motion = keys(external, group, got)
    milp_separation, milp_motion = keys(external, group, milp)
    assert separation == 0.0 and milp_separation <= 1e-8
    assert motion == pytest.approx(milp_motion, rel=0, abs=1e-8)
    if m % 2:  # an odd count: sum |w - e_a| has one minimiser on the interval of common w
        np.testing.assert_allclose(got, milp, rtol=0, atol=1e-7)


def test_most_groups_near_consensus_move_as_one_without_the_milp():
    # a shortcut only if it answers: over 200 fixed groups, most (measured 87%)
    answered = 0
    for seed in range(200):
        rng = np.random.default_rng(50_000 + seed)
        m = int(rng.integers(4, 9))
        group = connected_group(rng, m, int(rng.integers(1, 8)))
        answered += contacts._together(np.round(rng.uniform(-0.3, 0.3, m), 2), group) is not None
    assert answered > 150


def one_by_one(external, group, tolerance):
    """Every sign pattern by pattern_velocities alone: consistent ones and singular ones."""
    g, d, q = pattern_system(external, group)
    found, singular = {}, []
    for pattern in itertools.product((1, -1, 0), repeat=len(group)):
        sign = np.array(pattern, dtype=np.int8)
        try:
            v = pattern_velocities(external, g, d, q, sign, tolerance)
        except Singular:
            singular.append(pattern)
            continue
        if v is not None:
            found[pattern] = v
    return found, singular


@settings(max_examples=120, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 5), st.integers(0, 2), st.integers(0, 2))
def test_patterns_by_sliding_set_are_the_patterns_one_by_one(seed, m, extra, lags):
    rng = np.random.default_rng(seed)
    group = connected_group(rng, m, extra, lags)[:6]
    external = np.round(rng.uniform(-2, 2, m), 2)
    signs, velocities, singular = pattern_answers(external, group, 1e-12)
    found, alone_singular = one_by_one(external, group, 1e-12)
    assert sorted(map(tuple, signs.tolist())) == sorted(found)
    for sign, v in zip(signs, velocities, strict=True):
        np.testing.assert_allclose(v, found[tuple(sign.tolist())], rtol=0, atol=1e-12)
    assert sorted(map(tuple, singular.tolist())) == sorted(alone_singular)
    # the prune never drops a consistent pattern
    assert plausible(external, group, signs).all()


def test_the_prune_rules_out_most_patterns_of_a_tied_group():
    # a group at consensus with gains of two scales (the groups the MILP's tolerance misjudges)
    external = np.array([3.8674e-08, 0.0, 0.0, 1.8854e-08, 5.6561e-08])
    small, tiny = 1.9337e-08, 1.8854e-08
    group = [Contact(0, 1, small), Contact(0, 2, small), Contact(0, 3, small, tiny),
             Contact(1, 2, 0.0, 1.0), Contact(1, 3, 0.0, tiny), Contact(2, 3, 1.0, tiny),
             Contact(3, 4, tiny)]  # fmt: skip
    every = np.array(list(itertools.product((1, -1, 0), repeat=len(group))), np.int8)
    kept = plausible(external, group, every)
    found, _ = one_by_one(external, group, 0.0)
    assert all(kept[every.tolist().index(list(p))] for p in found)
    assert kept.sum() < 0.15 * len(every)  # measured 229 of 2,187


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 6), st.integers(1, 5))
def test_lp_on_highs_directly_matches_scipy_linprog(seed, n, rows):
    rng = np.random.default_rng(seed)
    cost = rng.normal(size=n)
    matrix = np.round(rng.normal(size=(rows, n)), 2) * (rng.random((rows, n)) < 0.7)
    low, high = -rng.uniform(0.5, 2, rows), rng.uniform(0.5, 2, rows)
    box = (np.full(n, -1.0), rng.uniform(0.5, 2, n))
    x = solve_program(cost, matrix, (low, high), box)
    reference = linprog(
        cost, A_ub=np.vstack([matrix, -matrix]), b_ub=np.concatenate([high, -low]),
        bounds=list(zip(*box, strict=True)), method="highs",
    )  # fmt: skip
    assert reference.status == 0 and x is not None  # x = 0 is feasible: rows hold 0
    assert cost @ x == pytest.approx(reference.fun, rel=0, abs=1e-9)
    assert np.all(matrix @ x >= low - 1e-9) and np.all(matrix @ x <= high + 1e-9)


def test_an_infeasible_program_is_none_and_a_milp_is_its_brute_force_optimum():
    assert solve_program(np.ones(1), np.ones((1, 1)), (np.array([2.0]), np.array([3.0])),
                         (np.zeros(1), np.ones(1))) is None  # fmt: skip
    rng = np.random.default_rng(7)
    values, weights = rng.integers(1, 20, 8).astype(float), rng.integers(1, 10, 8).astype(float)
    x = solve_program(-values, weights[None, :], (np.array([-np.inf]), np.array([20.0])),
                      (np.zeros(8), np.ones(8)), integer=np.ones(8, bool), kind="milp")  # fmt: skip
    best = max(
        values @ np.array(pick)
        for pick in itertools.product((0, 1), repeat=8)
        if weights @ np.array(pick) <= 20
    )
    assert x is not None and values @ np.round(x) == best


POOL = """
import os, sys, highspy, numpy as np
from optcoord.consensus.highs_programs import solve_program

def knapsack():
    values, weights = np.array([5.0, 4.0, 3.0]), np.array([[4.0, 3.0, 2.0]])
    return solve_program(-values, weights, (np.array([-np.inf]), np.array([5.0])),
                         (np.zeros(3), np.ones(3)), integer=np.ones(3, bool), kind="milp")

def other_user():
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.addVar(0.0, 1.0)
    h.changeColCost(0, -1.0)
    h.run()
    return h.getModelStatus() == highspy.HighsModelStatus.kOptimal

first = sys.argv[1]
ok = other_user() if first == "other" else True
x = knapsack()
threads = len(os.listdir("/proc/self/task"))
print(ok, other_user(), None if x is None else np.abs(np.round(x)).tolist(), threads, sep="|")
"""


@pytest.mark.parametrize("first", ["ours", "other"])
def test_the_programs_run_on_one_thread_or_on_a_pool_another_user_started(first):
    # HiGHS's pool is process-wide, and it refuses a thread count other than the one it was
    # started with: started by the programs it has one thread; started first by another user of
    # HiGHS (its default count), the programs take it as it is; both users solve either way
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, "-c", POOL, first], capture_output=True, text=True,
                          check=True, timeout=120, env=env)  # fmt: skip
    ok, again, x, threads = done.stdout.strip().splitlines()[-1].split("|")
    # the knapsack's optimum: values 4 + 3 of weights 3 + 2 = 5
    assert ok == again == "True" and x == "[0.0, 1.0, 1.0]", done.stdout
    if first == "ours":
        assert threads == "1", done.stdout  # no helper thread


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_a_triangle_that_cannot_move_as_one_is_enumerated_as_the_milp_solves_it(seed):
    # three agents on three surfaces: every contact sliding is a cycle (a singular system); once
    # the group is known not to move as one, the other 26 patterns decide it
    from optcoord.consensus.contact_patterns import enumerated_velocities

    rng = np.random.default_rng(seed)
    group = connected_group(rng, 3, 1)
    external = np.round(rng.uniform(-3, 3, 3), 2)
    if contacts._together(external, group) is not None:
        return  # it moves as one: that path answers
    plain = enumerated_velocities(external, group, 1e-12)  # None if the cycle is plausible
    found = enumerated_velocities(external, group, 1e-12, apart=True)  # seeds 0-299: 219 of 234
    if plain is not None:
        assert found is not None
        np.testing.assert_array_equal(found[0], plain[0])
    if found is not None:
        np.testing.assert_allclose(found[0], general_route(external, group), rtol=0, atol=1e-7)


def test_most_triangles_that_cannot_move_as_one_are_enumerated_without_the_milp():
    # a shortcut only if it answers: over 300 fixed triangles, of those that cannot move as one
    # (234), the enumeration answers 219 once it is told so, each as the MILP route does
    from optcoord.consensus.contact_patterns import enumerated_velocities

    apart = answered = 0
    for seed in range(300):
        rng = np.random.default_rng(seed)
        group = connected_group(rng, 3, 1)
        external = np.round(rng.uniform(-3, 3, 3), 2)
        if contacts._together(external, group) is not None:
            continue
        apart += 1
        found = enumerated_velocities(external, group, 1e-12, apart=True)
        if found is not None:
            answered += 1
            np.testing.assert_allclose(found[0], general_route(external, group), rtol=0, atol=1e-7)
    assert apart > 200 and answered > 0.9 * apart


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_groups_the_milp_answers_keep_its_least_separation_then_move_least(seed):
    # against every sign pattern solved (contacts._exhaustive, the slow exact reference): the
    # answer separates no more, and among the least separations moves no more.  Measured on 232
    # groups of 4-7 contacts: none worse by more than 3.2e-10.  A polish of the first MILP's
    # pattern alone fails this on 29 of them (its tie-break raises the separation)
    rng = np.random.default_rng(seed)
    m = int(rng.integers(3, 6))
    group = connected_group(rng, m, int(rng.integers(1, 4)), int(rng.integers(0, 2)))[:7]
    external = np.round(rng.uniform(-1.5, 1.5, m), 2)
    if rng.integers(0, 2):
        external[rng.integers(0, m)] = 0.0
    every = contacts._exhaustive(external, group)
    if len(group) <= 3 or every is None:
        return
    got = keys(external, group, contact_velocities(external, group))
    least = keys(external, group, every)
    assert got[0] <= least[0] + 1e-9
    if got[0] >= least[0] - 1e-9:
        assert got[1] <= least[1] + 1e-9


def test_a_group_equal_to_rounding_gets_one_answer():
    # six agents, ten surfaces, met in two simulations of one network whose states differed by
    # rounding (3e-16 in the constant terms, 9e-16 in the gains): the MILP returned patterns
    # that differ in contacts at rate zero, and the polish of each moved the five sliding
    # agents at -0.0314 or -0.0538; -0.0538 is the convention's (every pattern solved)
    surfaces = [(0, 1, 0.1780695559241345, 0.0), (0, 2, 0.0, 0.0818956904311635),
                (0, 3, 0.1780695559241345, 0.026882704372324383), (0, 4, 0.0, 0.14287246316056854),
                (1, 2, 0.0, 0.0818956904311635), (1, 3, 0.10038810654186126, 0.0),
                (2, 4, 0.0818956904311635, 0.0), (2, 5, 0.0818956904311635, 0.13682452964127403),
                (3, 4, 0.026882704372324383, 0.14287246316056854),
                (4, 5, 0.14287246316056854, 0.13682452964127403)]  # fmt: skip
    external = np.array([-0.5342086677724035, 0.0, -0.0818956904311635, 0.0, 0.0, 0.0])
    answers = []
    for nudge in (0.0, 3e-16):
        group = [Contact(a, b, g + nudge, h + nudge * (h > 0)) for a, b, g, h in surfaces]
        e = external + nudge * (external != 0)
        answers.append(contact_velocities(e, group))
        np.testing.assert_allclose(answers[-1], contacts._exhaustive(e, group), rtol=0, atol=1e-9)
    np.testing.assert_allclose(answers[0], answers[1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(answers[0][1:], -0.05376541, atol=1e-8)
