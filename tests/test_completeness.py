import numpy as np
import pytest
import scipy.sparse as sp
from conftest import has_spanning_tree, reach_closure
from hypothesis import given, settings
from hypothesis import strategies as st
from problems import SEQUENCE_5, SEQUENCE_7, random_sequence

from optcoord.model.network import SwitchingSequence
from verify import completeness
from verify.completeness import (
    CONDITION,
    _canonical,
    _topological_labels,
    canonical_form,
    check_matrix,
    check_sequence,
    minimal_complete_subsequence,
)
from verify.inputs import InvalidInput

# report (7)
S7 = SEQUENCE_7
# discontinuous-control paper (5), Example 1
S5 = SEQUENCE_5


def test_report_sequence_7_is_complete_with_the_reports_block_structure():
    v = check_sequence(S7, periodic=True)
    assert v.holds and v.margin == 0.0
    window = v.witness["windows"][0]
    # the report's union has blocks {1, 2} and {3} (1-based): root block {0, 1}
    assert window["root_block"].tolist() == [0, 1]
    assert window["block_sizes"].tolist() == [2, 1]
    form = canonical_form(np.maximum.reduce([np.array(m) for m in S7]))
    assert [b.tolist() for b in form.blocks] == [[0, 1], [2]]


def test_report_sequence_5_and_its_subsequences():
    assert check_sequence(S5, periodic=True).holds
    assert check_sequence([S5[0], S5[2]], periodic=True).holds
    alone = check_sequence([S5[1]], periodic=True)
    assert not alone.holds
    groups = sorted(g.tolist() for g in alone.counterexample["groups"])
    assert groups == [[1], [2]]  # agent 1 and agent 2 (0-based) hear nobody from outside
    assert alone.counterexample["first_failing_window"] == {"start": 0, "matrices": [0]}
    assert alone.margin == -1.0


def test_windowed_uniform_completeness_on_sequence_7():
    # windows of 3 consecutive matrices of (7), cyclically: {S4, S1, S2} misses agent 2's link
    v = check_sequence(S7, window=3, periodic=True)
    assert not v.holds
    assert v.counterexample["first_failing_window"]["matrices"] == [3, 0, 1]
    assert check_sequence(S7, window=4, periodic=True).holds
    assert check_sequence(S7, window=3).holds  # finite: windows [0,1,2] and [1,2,3] only
    finite = check_sequence(S7[2:] + S7[:2], window=3)  # S3 S4 S1 S2: second window fails
    assert not finite.holds
    assert finite.to_dict()["first_failing_window"] == {"start": 1, "matrices": [1, 2, 3]}


def witness_is_valid(witness, mats, n):
    """Re-check a witness from the matrices alone."""
    dense = [np.asarray(sp.csr_array(m).toarray() if sp.issparse(m) else m) for m in mats]
    for w in witness["windows"]:
        assert np.asarray(w["tree"]).dtype.kind == "i", "tree rows are integers"
        tree = np.asarray(w["tree"]).reshape(-1, 3)
        members = set(w["matrices"])
        root = int(w["root_block"][0])
        order = list(w["matrices"])
        for sender, receiver, k in tree:
            assert k in members
            assert dense[k][receiver][sender] == 1, "tree edge absent from its named matrix"
            earlier = order[: order.index(k)]  # the named matrix is the first that holds it
            assert all(dense[m][receiver][sender] == 0 for m in earlier)
        k_all = len(mats)
        assert order == [(w["start"] + i) % k_all for i in range(len(order))]
        assert len(tree) == n - 1
        assert sorted(tree[:, 1].tolist()) == sorted(set(range(n)) - {root})
        parent = {int(r): int(s) for s, r, _ in tree}
        for agent in range(n):  # every agent reaches the root through the tree
            seen, a = set(), agent
            while a != root:
                assert a not in seen
                seen.add(a)
                a = parent[a]
        perm = np.asarray(w["permutation"])
        assert sorted(perm.tolist()) == list(range(n))
        union = np.maximum.reduce([dense[k] for k in w["matrices"]])
        assert_block_lower_triangular(union, perm, np.asarray(w["block_sizes"]))
        closure = reach_closure(union)
        assert all(closure[root, :]), "root block does not reach every agent"
    return True


def assert_block_lower_triangular(union, perm, sizes):
    p = union[np.ix_(perm, perm)]
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    closure = reach_closure(union)
    for b in range(len(sizes)):
        lo, hi = offsets[b], offsets[b + 1]
        assert not p[lo:hi, hi:].any(), "a block receives from a later block"
        members = perm[lo:hi]
        assert closure[np.ix_(members, members)].all(), "a block is not strongly connected"
        outside = np.setdiff1d(perm, members)
        # blocks are maximal: no agent outside both reaches and is reached by the block
        both = closure[np.ix_(outside, members)].any(axis=1) & closure[
            np.ix_(members, outside)
        ].any(axis=0)
        assert not both.any()


@st.composite
def sequences(draw):
    n = draw(st.integers(1, 7))
    k = draw(st.integers(1, 5))
    p = draw(st.floats(0.0, 0.5))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return random_sequence(rng, n, k, p)


@settings(max_examples=300, deadline=None)
@given(sequences(), st.booleans())
def test_whole_list_verdict_equals_brute_force(mats, sparse_input):
    union = np.maximum.reduce(mats)
    given_mats = [sp.csr_array(m) for m in mats] if sparse_input else mats
    v = check_sequence(given_mats)
    assert v.holds == has_spanning_tree(union)
    if v.holds:
        assert witness_is_valid(v.witness, mats, union.shape[0])
    else:
        groups = v.counterexample["groups"]
        assert len(groups) >= 2 and v.margin == 1 - len(groups)
        # each group receives from nobody outside itself, and every agent is reached by one
        reached = np.zeros(union.shape[0], dtype=bool)
        closure = reach_closure(union)
        for g in groups:
            outside = np.setdiff1d(np.arange(union.shape[0]), g)
            assert not union[np.ix_(g, outside)].any()
            reached |= closure[g].any(axis=0)
        assert reached.all()


@settings(max_examples=200, deadline=None)
@given(sequences(), st.integers(1, 5), st.booleans())
def test_windowed_verdict_equals_brute_force(mats, window, periodic):
    k, asked = len(mats), window
    if not periodic and window > k:
        with pytest.raises(InvalidInput):
            check_sequence(mats, window=window, periodic=periodic)
        return
    if periodic and window >= k:  # every window holds the whole period: checked once, as K
        window = k
        starts = range(1)
    else:
        starts = range(k) if periodic else range(k - window + 1)
    expected_fail = None
    for s in starts:
        members = [(s + w) % k for w in range(window)]
        if not has_spanning_tree(np.maximum.reduce([mats[m] for m in members])):
            expected_fail = {"start": s, "matrices": members}
            break
    v = check_sequence(mats, window=asked, periodic=periodic)
    assert v.holds == (expected_fail is None)
    if v.holds:
        assert len(v.witness["windows"]) == len(starts)
        assert v.witness["window"] == window
        assert witness_is_valid(v.witness, mats, mats[0].shape[0])
    else:
        assert v.counterexample["first_failing_window"] == expected_fail


@settings(max_examples=200, deadline=None)
@given(sequences())
def test_canonical_form_without_scipys_order_agrees(mats):
    """The Kahn fallback and the fast path give valid canonical forms of the same blocks."""
    union = np.maximum.reduce(mats)
    csr = sp.csr_array(union.astype(np.int8))
    fast, slow = _canonical(csr), _canonical(csr, trust_scipy_order=False)
    for form in (fast, slow):
        assert_block_lower_triangular(union, form.permutation, form.block_sizes)
        assert form.complete == has_spanning_tree(union)
    assert sorted(map(sorted, (b.tolist() for b in fast.blocks))) == sorted(
        map(sorted, (b.tolist() for b in slow.blocks))
    )


def test_minimal_complete_subsequence():
    keep = minimal_complete_subsequence(S5)
    assert keep is not None and check_sequence([S5[i] for i in keep]).holds
    for drop in keep:  # minimal: no index can be removed
        rest = [S5[i] for i in keep if i != drop]
        assert not rest or not check_sequence(rest).holds
    assert minimal_complete_subsequence([S5[1]]) is None


def test_inputs_accepted_and_rejected():
    seq = SwitchingSequence(S5, 0.1, periodic=True)
    assert check_sequence(seq.sparse_matrices(), periodic=seq.periodic).holds
    assert not check_sequence(seq.sparse_matrices(), window=1).holds
    assert check_sequence(np.array(S5)).holds
    assert check_matrix(S5[0]).holds is False
    assert check_matrix(np.eye(1)).holds
    with pytest.raises(InvalidInput, match="same size"):
        check_sequence([S5[0], np.eye(2)])
    with pytest.raises(InvalidInput):
        check_sequence([[[0, 0], [0, 1]]])
    with pytest.raises(InvalidInput, match="window"):
        check_sequence(S5, window=0)
    with pytest.raises(InvalidInput):
        check_sequence([])


def test_large_sparse_chain_is_decided_and_witnessed():
    n = 5000
    chain = sp.csr_array(sp.eye_array(n) + sp.eye_array(n, k=-1))  # i receives from i - 1
    v = check_sequence([chain])
    assert v.holds
    tree = v.witness["windows"][0]["tree"]
    assert len(tree) == n - 1 and v.witness["windows"][0]["root_block"].tolist() == [0]
    assert (tree[:, 0] == tree[:, 1] - 1).all()
    broken = chain.tolil()
    broken[n // 2, n // 2 - 1] = 0
    v = check_sequence([sp.csr_array(broken)])
    assert not v.holds
    assert sorted(g[0] for g in v.counterexample["groups"]) == [0, n // 2]


def test_module_names_its_condition():
    assert completeness.CONDITION == "sequential completeness"


def test_a_periodic_window_far_beyond_the_period_is_one_union():
    """A window of 10**18 on a 3-matrix period is answered as the window of 3, at once (issue
    11: the list of members was built first)."""
    ring = SEQUENCE_5
    huge = check_sequence(ring, window=10**18, periodic=True)
    three = check_sequence(ring, window=3, periodic=True)
    assert huge.holds and three.holds
    assert huge.witness["window"] == 3 and len(huge.witness["windows"]) == 1
    assert not check_sequence(ring[:1] * 2, window=10**18, periodic=True).holds


def test_verdict_texts_keys_and_modes_are_exact():
    """What a user reads: the scope of each mode, the span of a failing union, the keys."""
    assert CONDITION == "sequential completeness"
    ring = S5
    whole = check_sequence(ring)
    assert whole.witness["mode"] == "union" and whole.witness["window"] == 3
    assert whole.message == (
        "complete: the union of the whole list has a spanning tree (1 window(s) checked)"
    )
    period = check_sequence(ring, periodic=True)
    assert period.witness["mode"] == "periodic"
    assert period.message == (
        "complete: the union of one period has a spanning tree (1 window(s) checked)"
    )
    windowed = check_sequence(S7, window=3)
    assert windowed.witness["mode"] == "window" and windowed.witness["window"] == 3
    assert windowed.message == (
        "complete: the union of every window of 3 consecutive matrices has a spanning tree "
        "(2 window(s) checked)"
    )
    assert [w["start"] for w in windowed.witness["windows"]] == [0, 1]
    cyclic = check_sequence(S7, window=4, periodic=True)  # W = K: the one window of the period
    assert cyclic.witness["mode"] == "window" and len(cyclic.witness["windows"]) == 1
    assert check_sequence(S7, window=2).witness is None  # fails
    for v in (whole, period, windowed):
        assert (v.condition, v.margin, v.tolerance) == (CONDITION, 0.0, 0.0)
    assert check_sequence(ring, witness=False).witness is None
    isolated = np.eye(3, dtype=int)
    short = check_sequence([isolated] * 3)
    assert short.message == (
        "not complete: the union of matrices [0, 1, 2] has 3 groups that receive from nobody "
        "outside their group"
    )
    assert (short.condition, short.margin, short.tolerance) == (CONDITION, -2.0, 0.0)
    long = check_sequence([isolated] * 4)
    assert "the union of matrices 0..3 has 3 groups" in long.message


def test_kahn_relabelling_orders_any_condensation():
    """The fallback used when scipy's component labels are not topological, on labels that are
    deliberately not: every inter-component edge must go from a lower to a higher label."""
    rng = np.random.default_rng(5)
    for _ in range(50):
        n_comp = int(rng.integers(1, 8))
        order = rng.permutation(n_comp)  # a hidden topological order
        pairs = [(a, b) for a in range(n_comp) for b in range(n_comp) if order[a] < order[b]]
        chosen = [p for p in pairs if rng.random() < 0.5] * 2  # duplicates, as rows give them
        src = np.array([a for a, _ in chosen], dtype=np.intp)
        dst = np.array([b for _, b in chosen], dtype=np.intp)
        labels = rng.integers(0, n_comp, size=12).astype(np.intp)
        labels[:n_comp] = np.arange(n_comp)
        new = _topological_labels(n_comp, labels, src, dst)
        assert new.dtype == np.intp
        relabel = dict(zip(labels.tolist(), new.tolist(), strict=True))
        assert sorted(relabel.values()) == list(range(n_comp))
        assert all(relabel[a] < relabel[b] for a, b in zip(src, dst, strict=True))


def test_window_must_be_a_positive_integer_not_a_boolean():
    for bad in (True, 0, 2.5, -1):
        with pytest.raises(InvalidInput, match="window: expected a positive integer"):
            check_sequence(S5, window=bad)
    with pytest.raises(InvalidInput, match="window: 5 is longer than the sequence of 3 matrices"):
        check_sequence(S5, window=5)
    assert check_sequence(S5, window=3.0).holds  # an integral float is the integer


def test_block_of_names_each_agents_block_in_canonical_order():
    form = canonical_form([[1, 1, 0], [1, 1, 0], [1, 0, 1]])
    assert form.block_of.tolist() == [0, 0, 1]
    for b, members in enumerate(form.blocks):
        assert all(form.block_of[i] == b for i in members)


def test_permuted_is_the_matrix_in_canonical_order():
    s = [[1, 0, 1], [0, 1, 0], [0, 1, 1]]  # 1 -> 2 -> 0: blocks {1}, {2}, {0}
    form = canonical_form(s)
    assert form.permutation.tolist() == [1, 2, 0]
    expected = np.array([[1, 0, 0], [1, 1, 0], [0, 1, 1]], dtype=np.int8)
    assert np.array_equal(form.permuted(s), expected) and form.permuted(s).dtype == np.int8


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("window", [30, 52, 53, 60])
def test_long_periodic_windows_name_the_first_holder(seed, window):
    # 70 sparse matrices: windows of 30 and 52 read the first holder from the union's position
    # bits, whose positions wrap (start + w runs past 52 and past the period); 53 and 60 are
    # beyond the bits and search the members
    rng = np.random.default_rng(seed)
    n, k = 5, 70
    mats = []
    for _ in range(k):
        m = np.eye(n, dtype=np.int64)
        i, j = rng.integers(0, n, 2)
        m[i, j] = 1
        mats.append(m)
    v = check_sequence(mats, window=window, periodic=True)
    complete = [
        has_spanning_tree(np.maximum.reduce([mats[(s + w) % k] for w in range(window)]))
        for s in range(k)
    ]
    assert v.holds == all(complete)
    if v.holds:
        assert witness_is_valid(v.witness, mats, n)
    else:
        assert v.counterexample["first_failing_window"]["start"] == complete.index(False)


def test_a_link_that_leaves_the_window_is_gone_from_its_union():
    # windows of 2 over [S_a, I, I, S_a]: [0, 1] has agent 1's link, [1, 2] has none - the
    # link that left must not survive as a stored zero (csgraph counts stored zeros as edges)
    chain = np.array([[1, 0], [1, 1]])
    alone = np.eye(2, dtype=int)
    v = check_sequence([chain, alone, alone, chain], window=2)
    assert not v.holds
    assert v.counterexample["first_failing_window"] == {"start": 1, "matrices": [1, 2]}
    periodic = check_sequence([chain, alone, alone], window=2, periodic=True)
    assert periodic.counterexample["first_failing_window"]["start"] == 1


def test_a_periodic_window_shorter_than_the_period_is_mode_window():
    held = check_sequence([[[1, 0], [1, 1]]] * 3, window=2, periodic=True)
    assert held.holds and held.witness["mode"] == "window" and held.witness["window"] == 2
    assert witness_is_valid(held.witness, [[[1, 0], [1, 1]]] * 3, 2)
