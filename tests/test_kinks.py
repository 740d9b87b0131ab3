"""The kink index of the simulator's signal history against a slow reference: for each query,
the first recorded kink of that agent strictly after the query time."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from optcoord.consensus.trajectory import SignalHistory


def slow_first_after(log, agent, after):
    later = [t for a, t in log if a == agent and t > after]
    return min(later, default=np.inf)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 6),
    st.lists(st.lists(st.integers(0, 5), max_size=6), min_size=1, max_size=40),
    st.integers(0, 2**32 - 1),
)
def test_next_kink_matches_a_scan_of_the_log(n, changes, seed):
    rng = np.random.default_rng(seed)
    hist = SignalHistory(0.0, np.zeros(n))
    log = []
    for step, agents in enumerate(changes, start=1):
        t = 0.5 * step
        chosen = np.unique([a % n for a in agents]).astype(np.intp)
        hist._kinks.add(t, chosen)
        log += [(int(a), t) for a in chosen]
        if step % 7 == 0:
            hist._kinks._rebuild()  # the held/pending split at many places
        who = rng.integers(0, n, 5)
        when = rng.choice(np.arange(-1.0, t + 1.0, 0.25), 5)
        got = hist._kinks.first_after(who, when)
        want = [slow_first_after(log, int(a), float(s)) for a, s in zip(who, when, strict=True)]
        np.testing.assert_array_equal(got, want)


def test_set_velocity_records_kinks_only_where_the_velocity_changes():
    hist = SignalHistory(0.0, np.zeros(3))
    hist.set_velocity(0.0, np.array([1.0, 0.0, -1.0]))
    hist.set_velocity(1.0, np.array([1.0, 2.0, -1.0]))
    got = hist.next_kink(np.array([0, 1, 2, 1]), np.array([-1.0, 0.5, 0.0, 1.0]))
    np.testing.assert_array_equal(got, [0.0, 1.0, np.inf, np.inf])
