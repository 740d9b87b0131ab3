import numpy as np
import pytest
import scipy.sparse as sp
from numpy.testing import assert_allclose, assert_array_equal

from optcoord.errors import DimensionError, TopologyError
from optcoord.model.network import (
    SwitchingSequence,
    Topology,
    delay_matrix,
    pinning,
    range_topology,
    union,
)

S_A = [[1, 0, 0], [1, 1, 0], [0, 0, 1]]
S_B = [[1, 0, 1], [0, 1, 0], [0, 0, 1]]


def test_neighbours_exclude_self_and_follow_rows():
    t = Topology([[1, 1, 1], [0, 1, 0], [1, 0, 1]])
    assert t.neighbours(0).tolist() == [1, 2]
    assert t.neighbours(1).tolist() == []
    assert t.neighbours(2).tolist() == [0]


def test_laplacian_matches_definition_and_annihilates_ones():
    rng = np.random.default_rng(1)
    s = (rng.random((7, 7)) < 0.4).astype(int)
    np.fill_diagonal(s, 1)
    lap = Topology(s).laplacian().toarray()
    expected = np.diag(s.sum(axis=1)) - s  # the Laplacian D - S, written out
    assert_allclose(lap, expected, atol=0)
    assert_allclose(lap @ np.ones(7), 0.0, atol=0)


@pytest.mark.parametrize(
    ("matrix", "error", "fragment"),
    [
        ([[1, 2], [0, 1]], TopologyError, "0 or 1"),
        ([[0, 0], [0, 1]], TopologyError, "S[0][0] must be 1"),
        ([[1, np.nan], [0, 1]], TopologyError, "NaN"),
        ([[1, 0, 0], [0, 1, 0]], DimensionError, "square"),
        ([1, 0, 1], DimensionError, "2-D"),
        ([[1, 0.5], [0, 1]], TopologyError, "0 or 1"),
    ],
)
def test_invalid_matrices_are_rejected(matrix, error, fragment):
    with pytest.raises(error, match=None) as info:
        Topology(matrix)
    assert fragment in str(info.value)


def test_sparse_input_equals_dense_input():
    assert Topology(sp.csr_array(np.array(S_A))) == Topology(S_A)
    assert Topology(sp.coo_matrix(np.array(S_A))) == Topology(S_A)


def test_from_edges_builds_the_same_matrix():
    t = Topology.from_edges(3, [[1, 0], [1, 0]])
    assert_array_equal(t.to_dense(), S_A)
    with pytest.raises(DimensionError):
        Topology.from_edges(3, [[3, 0]])


def test_union_is_bitwise_or():
    u = union([S_A, S_B]).to_dense()
    assert_array_equal(u, np.maximum(np.array(S_A), np.array(S_B)))
    with pytest.raises(DimensionError, match="same size"):
        union([S_A, np.eye(2)])


def test_switching_times_periodic_and_finite():
    seq = SwitchingSequence([S_A, S_B], [0.1, 0.3], periodic=True)
    assert_allclose(seq.switching_times(1.0), [0.0, 0.1, 0.4, 0.5, 0.8, 0.9])
    assert [seq.index_at_time(t) for t in (0.05, 0.2, 0.45, 0.85)] == [0, 1, 0, 0]
    assert [seq.index_at_instant(k) for k in range(5)] == [0, 1, 0, 1, 0]
    finite = SwitchingSequence([S_A, S_B], 0.5)
    assert_allclose(finite.switching_times(10.0), [0.0, 0.5])
    assert finite.index_at_time(7.0) == 1  # the last matrix holds after the list
    assert finite.index_at_instant(9) == 1


def test_dwell_bounds_are_enforced():
    seq = SwitchingSequence([S_A, S_B], [0.1, 0.2], dwell_lower=0.05, dwell_upper=0.25)
    assert (seq.dwell_lower, seq.dwell_upper) == (0.05, 0.25)
    default = SwitchingSequence([S_A, S_B], [0.1, 0.2])
    assert (default.dwell_lower, default.dwell_upper) == (0.1, 0.2)
    with pytest.raises(TopologyError, match=r"dwell\[1\]"):
        SwitchingSequence([S_A, S_B], [0.1, 0.3], dwell_upper=0.25)
    with pytest.raises(TopologyError, match=r"dwell\[0\]"):
        SwitchingSequence([S_A, S_B], [-0.1, 0.3])
    with pytest.raises(DimensionError, match="one per matrix"):
        SwitchingSequence([S_A, S_B], [0.1, 0.2, 0.3])
    with pytest.raises(TopologyError, match="t0"):
        SwitchingSequence([S_A], 0.1, t0=-1.0)
    with pytest.raises(TopologyError, match="horizon"):
        default.switching_times(-1.0)


def test_delays():
    tau = delay_matrix(0.2, 3)
    assert_allclose(np.diag(tau), 0.0)
    assert_allclose(tau[0, 1], 0.2)
    seq = SwitchingSequence([S_A], 1.0, delay=[[0, 0.1, 0.3], [0.2, 0, 0], [0, 0, 0]])
    assert seq.delay_bound == pytest.approx(0.3)
    with pytest.raises(TopologyError, match="delay"):
        delay_matrix(-0.1, 3)
    with pytest.raises(TopologyError, match=r"delay\[1\]\[1\]"):
        delay_matrix([[0, 0], [0, 1.0]], 2)
    with pytest.raises(DimensionError):
        delay_matrix([[0, 0]], 2)


def test_pinning():
    assert_allclose(pinning([0, 1, 0.5]), np.diag([0, 1, 0.5]))
    with pytest.raises(TopologyError):
        pinning([0, -1, 0])
    with pytest.raises(DimensionError):
        pinning([0, 1], n_agents=3)


def test_range_topology_matches_pairwise_distances():
    rng = np.random.default_rng(3)
    p = rng.random((40, 2))
    t = range_topology(p, 0.25).to_dense()
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
    assert_array_equal(t, (d <= 0.25).astype(np.int8))
    with pytest.raises(TopologyError):
        range_topology(p, -1.0)
