"""The window search of the contraction check (18)-(19) against the search it replaced: for
every start, try every end and re-check the union (cubic when no window is complete).
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from problems import first_complete_windows, random_sequence

from verify import lyapunov
from verify.completeness import check_sequence
from verify.lyapunov import _shortest_complete_windows


@st.composite
def sequences(draw):
    n = draw(st.integers(1, 5))
    k = draw(st.integers(0, 9))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return random_sequence(rng, n, k, draw(st.floats(0.0, 0.6)), np.int8)


@settings(max_examples=300, deadline=None)
@given(sequences())
def test_two_pointer_search_equals_the_exhaustive_one(mats):
    assert _shortest_complete_windows(mats) == first_complete_windows(mats)


def test_no_complete_window_is_found_in_linear_work(monkeypatch):
    """Three hundred instants of a network that is never complete: the answer is "nothing to
    check", and the search makes a linear number of completeness checks (counted, not timed)."""
    mats = [np.eye(4, dtype=np.int8)] * 300
    calls = []

    def counting(*args, **kwargs):
        calls.append(1)
        return check_sequence(*args, **kwargs)

    monkeypatch.setattr(lyapunov, "check_sequence", counting)
    assert _shortest_complete_windows(mats) == []
    t = np.linspace(0.0, 300.0, 301)
    x = np.tile(np.array([[0.0], [1.0], [2.0], [3.0]]), (301, 1, 1))
    verdict = lyapunov.check_contraction(t, x, np.arange(300.0), np.stack(mats))
    assert len(calls) <= 2 * 2 * 300
    assert not verdict.holds and verdict.counterexample["reason"] == "no complete window to check"


def test_a_run_repeating_its_networks_matrices_checks_each_set_of_them_once(monkeypatch):
    """A period of three matrices repeated over 240 instants (the run of a periodic network):
    the same windows as the exhaustive search, from one completeness check per set of distinct
    matrices a window holds (at most 2**3 - 1), not one per step."""
    rng = np.random.default_rng(3)
    period = random_sequence(rng, 6, 3, 0.25, np.int8)
    mats = [period[k % 3] for k in range(240)]
    calls = []

    def counting(*args, **kwargs):
        calls.append(1)
        return check_sequence(*args, **kwargs)

    monkeypatch.setattr(lyapunov, "check_sequence", counting)
    found = _shortest_complete_windows(mats)
    assert len(calls) <= 7
    monkeypatch.undo()
    assert found == first_complete_windows(mats)
