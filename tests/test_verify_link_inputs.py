"""The checkers' link-level readers (verify.inputs, verify.trajectories) against slow references
and their exact messages: what the sparse checks read must be right on its own."""

from collections.abc import Sequence

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from verify.inputs import InvalidInput, delay_on_links, instant_matrices
from verify.trajectories import interpolate_agents


def slow_value(t, x, q, agent):
    """x_agent at q: constant outside [t0, tT]; at a repeated time the later sample wins."""
    if q <= t[0]:
        return x[0, agent] if q < t[0] else x[max(k for k in range(len(t)) if t[k] == t[0]), agent]
    last = max(k for k in range(len(t)) if t[k] <= q)
    if last == len(t) - 1:
        return x[last, agent]
    w = (q - t[last]) / (t[last + 1] - t[last])
    return x[last, agent] + w * (x[last + 1, agent] - x[last, agent])


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.integers(0, 6), min_size=2, max_size=8),
    st.lists(st.tuples(st.integers(-2, 16), st.integers(0, 2)), min_size=1, max_size=10),
    st.integers(0, 2**32 - 1),
)
def test_interpolate_agents_is_the_slow_reference(steps, queries, seed):
    t = np.cumsum(np.asarray(steps, dtype=float)) / 2  # repeated times where a step is 0
    x = np.random.default_rng(seed).normal(size=(t.size, 3, 2))
    q = np.array([a / 4 for a, _ in queries])
    agents = np.array([b for _, b in queries])
    got = interpolate_agents(t, x, q, agents)
    assert got.shape == (q.size, 2) and got.dtype == np.float64
    want = np.array([slow_value(t, x, s, a) for s, a in zip(q, agents, strict=True)])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_interpolate_agents_broadcasts_times_against_agents():
    t = np.array([0.0, 1.0])
    x = np.array([[[0.0], [10.0]], [[2.0], [30.0]]])
    got = interpolate_agents(t, x, np.array([[0.5], [1.0]]), np.array([0, 1]))
    np.testing.assert_array_equal(got[..., 0], [[1.0, 20.0], [2.0, 30.0]])


def test_delays_on_links_from_a_number_or_a_matrix_and_never_on_the_diagonal():
    rows, cols = np.array([0, 1, 2, 2]), np.array([1, 1, 0, 2])
    np.testing.assert_array_equal(delay_on_links(0.5, rows, cols, 3), [0.5, 0.0, 0.5, 0.0])
    tau = np.arange(9.0).reshape(3, 3)  # a nonzero diagonal is still read as no delay
    got = delay_on_links(tau, rows, cols, 3)
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, [1.0, 0.0, 6.0, 0.0])
    with pytest.raises(InvalidInput) as err:
        delay_on_links(np.zeros((2, 2)), rows, cols, 3)
    assert str(err.value) == "delay: expected one number or (3, 3), got shape (2, 2)"
    with pytest.raises(InvalidInput) as err:
        delay_on_links(np.nan, rows, cols, 3)
    assert str(err.value) == "delay: expected finite numbers"


def test_instant_matrices_read_dense_and_sparse_alike():
    dense = np.array([[[0, 2], [1, 0]]])
    from_dense = instant_matrices(dense, 1, 2, "alpha")
    coo = sp.coo_array(([1, 1, 1], ([0, 0, 1], [1, 1, 0])), shape=(2, 2))  # (0, 1) given twice
    from_sparse = instant_matrices([coo], 1, 2, "alpha")
    for got in (from_dense, from_sparse):
        assert got[0].dtype == np.float64 and got[0].has_canonical_format
        np.testing.assert_array_equal(got[0].toarray(), [[0.0, 2.0], [1.0, 0.0]])
    nested = instant_matrices([[[0, 1], [0, 0]]], 1, 2, "alpha")
    np.testing.assert_array_equal(nested[0].toarray(), [[0.0, 1.0], [0.0, 0.0]])


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (np.zeros((2, 2, 2)), "alpha: expected (1, 2, 2), got shape (2, 2, 2)"),
        ([np.zeros((2, 2))] * 2, "alpha: expected 1 matrices (one per instant), got 2"),
        ([sp.csr_array(np.zeros((3, 3)))], "alpha[0]: expected (2, 2), got shape (3, 3)"),
        ([np.zeros((2, 3))], "alpha[0]: expected (2, 2), got shape (2, 3)"),
        (
            [sp.csr_array(np.array([[0.0, np.inf], [0.0, 0.0]]))],
            "alpha[0]: expected finite numbers",
        ),
        ([np.array([[0.0, np.nan], [0.0, 0.0]])], "alpha[0]: expected finite numbers"),
        ([np.array([[1j, 0], [0, 0]])], "alpha[0]: expected real numbers, got dtype complex128"),
        ([[[0.0, 1.0], [0.0]]], "alpha[0]: expected an array of numbers"),
    ],
)
def test_instant_matrices_name_what_is_wrong(value, message):
    with pytest.raises(InvalidInput) as err:
        instant_matrices(value, 1, 2, "alpha")
    assert str(err.value).startswith(message), str(err.value)


class _Matrices(Sequence):
    """A read-only sequence that is neither a list nor a tuple (as a trajectory's gains are)."""

    def __init__(self, items):
        self._items = list(items)

    def __getitem__(self, k):
        return self._items[k]

    def __len__(self):
        return len(self._items)


def test_any_sequence_of_matrices_is_read_as_a_list_is():
    # a sequence of K matrices is K matrices - not one (K, N, N) array of objects
    mats = [np.array([[1, 0], [1, 1]]), sp.csr_array(np.array([[1.0, 0.5], [0.0, 1.0]]))]
    as_list = instant_matrices(list(mats), 2, 2, "alpha")
    as_sequence = instant_matrices(_Matrices(mats), 2, 2, "alpha")
    for a, b in zip(as_list, as_sequence, strict=True):
        np.testing.assert_array_equal(a.toarray(), b.toarray())
    with pytest.raises(InvalidInput, match="expected real numbers"):
        instant_matrices("ab", 2, 2, "alpha")  # a string is not a sequence of matrices
    from verify.lyapunov import _patterns

    assert [m.toarray().tolist() for m in _patterns(_Matrices(mats))] == [
        [[1, 0], [1, 1]],
        [[1, 1], [0, 1]],
    ]
    from verify.verdict import to_jsonable

    assert to_jsonable(_Matrices([1, (2.0, np.int64(3))])) == [1, [2.0, 3]]
    assert to_jsonable("text") == "text"
