"""verify.trajectories.interpolate and the delay-window extremes of verify.lyapunov against slow
references written here."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from verify.lyapunov import _window_extremes
from verify.trajectories import interpolate


def slow_interpolate(t, x, q):
    """One query at a time: constant outside [t0, tT]; at a repeated time the later sample."""
    out = []
    for s in q:
        if s <= t[0]:
            i = max(k for k in range(len(t)) if t[k] == t[0]) if s == t[0] else 0
            out.append(x[i])
            continue
        if s >= t[-1]:
            out.append(x[-1])
            continue
        i = max(k for k in range(len(t)) if t[k] <= s)  # the last sample at or before s
        j = i + 1
        out.append(x[i] + (s - t[i]) / (t[j] - t[i]) * (x[j] - x[i]))
    return np.array(out)


@st.composite
def runs(draw):
    steps = draw(st.lists(st.sampled_from([0.0, 0.25, 0.5, 1.0]), min_size=1, max_size=8))
    t = np.concatenate([[0.0], np.cumsum(steps)])
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    x = rng.integers(-4, 5, size=(t.size, 3)).astype(float)
    return t, x


@settings(max_examples=200, deadline=None)
@given(runs(), st.lists(st.floats(-1.0, 10.0), min_size=1, max_size=6))
def test_interpolate_equals_the_slow_reference(run, queries):
    t, x = run
    q = np.array(queries + list(t))  # also exactly at every sample
    np.testing.assert_allclose(interpolate(t, x, q), slow_interpolate(t, x, q), atol=1e-12)
    assert interpolate(t, x, q.reshape(-1, 1)).shape == (q.size, 1, 3)


def slow_window_extremes(t, x, r):
    """Per coordinate, max/min over agents of x on [t_i - r, t_i]: the samples inside and the
    interpolated left end (x is piecewise linear between samples), by brute force."""
    hi, lo = [], []
    for ti in t:
        left = max(ti - r, t[0])
        inside = [x[k] for k in range(len(t)) if left <= t[k] <= ti]
        values = np.vstack([*inside, interpolate(t, x, np.array([left]))[0]])  # (M N, n)
        hi.append(values.max(axis=0))
        lo.append(values.min(axis=0))
    return np.array(hi), np.array(lo)


@settings(max_examples=200, deadline=None)
@given(runs(), st.sampled_from([0.0, 0.1, 0.25, 0.6, 1.0, 3.0]))
def test_window_extremes_equal_the_brute_force(run, r):
    t, x = run
    t = t + 1e-3 * np.arange(t.size)  # distinct times: the window reads x as a function of t
    xs = np.stack([x, -x], axis=2)  # (T, N, 2): two coordinates
    hi, lo = _window_extremes(t, xs, r)
    ref_hi, ref_lo = slow_window_extremes(t, xs, r)
    np.testing.assert_allclose(hi, ref_hi, atol=1e-12)
    np.testing.assert_allclose(lo, ref_lo, atol=1e-12)
