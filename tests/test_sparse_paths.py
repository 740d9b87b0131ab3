"""The link-by-link paths against the dense ones they replace.

* The simulator asks a GainSynthesizer for the gains of the links of S(t_k) alone, with what
  each receiver has of each sender (``_seen_links``); a plain callable gets the dense (N, N, n)
  ``seen``.  Both must give the same run, to the bit, delays included.
* The checkers take (K, N, N) arrays or sequences of sparse matrices: the same verdicts.
"""

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import example, given, settings
from hypothesis import strategies as st

from optcoord import limits
from optcoord.consensus.gains import GainSynthesizer
from optcoord.consensus.simulation import simulate_event_driven
from optcoord.errors import LimitError
from optcoord.model.network import SwitchingSequence
from verify.gain_conditions import check_gain_conditions, gain_condition_table
from verify.lyapunov import check_sign_consensus_lyapunov
from verify.run_consistency import check_run_consistency


def random_network(seed, n, k, delay):
    rng = np.random.default_rng(seed)
    mats = []
    for _ in range(k):
        m = (rng.random((n, n)) < 0.35).astype(int)
        np.fill_diagonal(m, 1)
        mats.append(m)
    tau = np.where(rng.random((n, n)) < 0.5, rng.uniform(0, 0.08, (n, n)), 0.0) if delay else 0.0
    if delay:
        np.fill_diagonal(tau, 0.0)
    seq = SwitchingSequence(mats, rng.uniform(0.05, 0.15, k), periodic=True, delay=tau)
    return seq, rng.normal(size=(n, 2 if seed % 3 == 0 else 1))


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 10**6), st.integers(2, 6), st.integers(1, 3), st.booleans())
def test_the_links_path_is_the_dense_path_to_the_bit(seed, n, k, delay):
    seq, x0 = random_network(seed, n, k, delay)
    synth = GainSynthesizer(seq, theorem=2 if delay else 1)
    sparse = simulate_event_driven(seq, x0, synth, horizon=0.6)
    dense = simulate_event_driven(seq, x0, lambda *a: synth.synthesize(*a), horizon=0.6)
    assert sparse.status == dense.status and sparse.events == dense.events
    np.testing.assert_array_equal(sparse.t, dense.t)
    np.testing.assert_array_equal(sparse.x, dense.x)
    for a, b in zip(sparse.alpha, dense.alpha, strict=True):
        np.testing.assert_array_equal(a.toarray(), b.toarray())


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 10**6), st.integers(2, 6), st.integers(1, 3), st.booleans())
@example(seed=0, n=3, k=2, delay=True)  # a delayed link back on an undelayed contact
@example(seed=166503, n=6, k=1, delay=True)  # a segment of 1.5e-11 s: the times' rounding
def test_the_checkers_give_the_same_verdicts_on_sparse_and_dense_input(seed, n, k, delay):
    seq, x0 = random_network(seed, n, k, delay)
    theorem = 2 if delay else 1
    run = simulate_event_driven(seq, x0, GainSynthesizer(seq, theorem=theorem), horizon=0.8)
    mats_sparse = [seq.matrices[i].matrix for i in run.matrix_index]
    mats_dense = np.asarray([m.toarray() for m in mats_sparse])
    alpha_dense = np.asarray([a.toarray() for a in run.alpha])
    options = {"dwell_upper": seq.dwell_upper, "delay": seq.delay, "theorem": theorem}
    args = (run.t, run.x, run.switch_times)
    table_s = gain_condition_table(*args, mats_sparse, list(run.alpha), **options)
    table_d = gain_condition_table(*args, mats_dense, alpha_dense, **options)
    for key, value in table_d.items():
        np.testing.assert_array_equal(table_s[key], value)
    assert (
        check_gain_conditions(*args, mats_sparse, list(run.alpha), **options).to_dict()
        == check_gain_conditions(*args, mats_dense, alpha_dense, **options).to_dict()
    )
    consistency = {
        "schedule": seq.switching_times(float(run.t[-1])),
        "initial": x0,
        "delay": seq.delay,
    }
    v_s = check_run_consistency(*args, list(run.alpha), **consistency)
    v_d = check_run_consistency(*args, alpha_dense, **consistency)
    assert v_s.holds and v_s.to_dict() == v_d.to_dict()
    r = seq.delay_bound if delay else 0.0
    assert (
        check_sign_consensus_lyapunov(*args, mats_sparse, delay_bound=r).to_dict()
        == check_sign_consensus_lyapunov(*args, mats_dense, delay_bound=r).to_dict()
    )


def test_a_wrong_gain_off_the_links_is_found_in_sparse_input():
    """A stray sparse entry (a gain on a link S lacks, or on the diagonal) is violation 4."""
    t, x = [0.0, 1.0], [[[0.0], [1.0], [2.0]]] * 2
    s = sp.csr_array(np.array([[1, 1, 0], [0, 1, 0], [0, 0, 1]]))
    for row, col in ((0, 2), (1, 1)):
        alpha = sp.csr_array(([0.1], ([row], [col])), shape=(3, 3))
        table = gain_condition_table(t, x, [0.0], [s], [alpha], dwell_upper=1.0)
        assert table["violation"][0, row] == 4 and table["margin"][0, row] == pytest.approx(-0.1)


def test_a_callable_gain_rule_above_dense_agents_is_refused():
    seq = SwitchingSequence([np.eye(3, dtype=int)], 1.0)
    with limits.using(limits.Limits(dense_agents=2)), pytest.raises(LimitError, match="callable"):
        simulate_event_driven(seq, [0.0, 1.0, 2.0], lambda *a: None, horizon=1.0)


def test_the_states_limit_stops_the_run_with_its_name():
    seq = SwitchingSequence([[[1, 0], [1, 1]]], 0.1, periodic=True)
    with limits.using(limits.Limits(states=20)):  # 10 samples of 2 agents x 1 coordinate
        run = simulate_event_driven(seq, [0.0, 1.0], GainSynthesizer(seq), horizon=5.0)
    assert run.status == "event_limit" and "the states limit (20 stored values" in run.message
    assert run.t.size <= 11


@pytest.mark.parametrize(("seed", "n", "k", "delay"), [(305, 4, 2, False), (1387, 6, 1, True)])
def test_a_near_consensus_run_is_accepted_by_the_consistency_check(seed, n, k, delay):
    seq, x0 = random_network(seed, n, k, delay)
    synth = GainSynthesizer(seq, theorem=2 if delay else 1)
    run = simulate_event_driven(seq, x0, synth, horizon=0.8)
    schedule = seq.switching_times(float(run.t[-1]))
    verdict = check_run_consistency(
        run.t, run.x, run.switch_times, list(run.alpha), schedule=schedule, initial=x0,
        delay=seq.delay,
    )  # fmt: skip
    assert verdict.holds
