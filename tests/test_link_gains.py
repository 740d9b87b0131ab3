"""Gain synthesis on the links alone: the same gains as the dense API, on any
instance, and a network of 10^5 agents synthesised without an N x N array."""

import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from optcoord.consensus.gains import OBJECTIVES, GainSettings, GainSynthesizer
from optcoord.model.network import SwitchingSequence, Topology


@st.composite
def instances(draw):
    n = draw(st.integers(1, 7))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    m = (rng.random((n, n)) < draw(st.floats(0.0, 0.9))).astype(int)
    np.fill_diagonal(m, 1)
    dims = draw(st.sampled_from([1, 2]))
    x = rng.integers(-2, 3, size=(n, dims)) / 2.0  # ties are common
    seen = x[None] + rng.choice([0.0, 0.0, 0.25], size=(n, n, dims))  # some delayed values
    return m, x, seen, rng


@settings(max_examples=150, deadline=None)
@given(instances(), st.sampled_from(OBJECTIVES), st.booleans(), st.booleans())
def test_links_and_dense_give_the_same_gains(inst, objective, lp, capped):
    m, x, seen, rng = inst
    if lp and objective not in ("balanced", "fastest"):
        lp = False
    n = len(x)
    options = {
        "objective": objective,
        "method": "lp" if lp else "auto",
        "link_cap": rng.uniform(0.2, 2.0, (n, n)) if capped else np.inf,
        "link_weights": rng.uniform(0.5, 2.0, (n, n)),
    }
    synth = GainSynthesizer(SwitchingSequence([m], 0.5), settings=GainSettings(**options))
    dense = synth.synthesize(0, 0.0, x, seen)
    edges = Topology(m).edges()
    sparse = synth.synthesize_links(0, 0.0, x, seen[edges[:, 0], edges[:, 1]])
    assert sparse.status == dense.status and sparse.agent == dense.agent
    assert sparse.alpha.nnz == len(edges)
    if lp:  # an LP optimum need not be unique: the same totals, within the same caps
        np.testing.assert_allclose(sparse.alpha.sum(axis=1), dense.alpha.sum(axis=1), atol=1e-7)
        assert np.all(sparse.alpha.toarray() <= np.where(m > 0, options["link_cap"], 0) + 1e-9)
    else:
        assert np.allclose(sparse.alpha.toarray(), dense.alpha, rtol=0, atol=1e-15)
    assert np.array_equal(sparse.cases, dense.cases) and np.array_equal(sparse.bound, dense.bound)


def test_a_hundred_thousand_agents_are_synthesised_without_n_by_n():
    """A directed ring of 10^5 agents with alternating states: each agent's bound and gain by
    hand, in a few tens of MB of allocations (a dense alpha alone would be 80 GB)."""
    n = 100_000
    ring = Topology.from_edges(n, np.column_stack([np.arange(n), (np.arange(n) + 1) % n]))
    seq = SwitchingSequence([ring], 0.5)
    x = np.where(np.arange(n) % 2 == 0, 1.0, 0.0)  # each agent's one neighbour differs by 1
    tracemalloc.start()
    try:
        result = GainSynthesizer(seq).synthesize_links(0, 0.0, x)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert result.success and result.alpha.shape == (n, n) and result.alpha.nnz == n
    assert np.allclose(result.bound, 1.0 / 0.5)  # |x_l - x_j| / c_upper
    assert np.allclose(result.alpha.data, 0.95 * 2.0)  # (1 - margin) B_l on the one link
    assert peak < 256 << 20, f"peak {peak / 2**20:.0f} MiB"
    with pytest.raises(ValueError, match=r"seen: expected shape \(100000, 1\)"):
        GainSynthesizer(seq).synthesize_links(0, 0.0, x, np.zeros(5))
