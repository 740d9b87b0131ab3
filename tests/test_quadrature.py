"""The quadrature rules of the learners, against exact integrals: their orders of accuracy."""

import numpy as np
import pytest

from optcoord.optimal.quadrature import interval_integrals


def slope(rule, steps):
    """The fitted log-log slope of the error of int_0^1 of e^t sin(3t) over 4 intervals."""
    exact_f = lambda s: np.exp(s) * (np.sin(3 * s) - 3 * np.cos(3 * s)) / 10  # noqa: E731
    errors, widths = [], []
    for per in steps:
        t = np.linspace(0.0, 1.0, 4 * per + 1)
        edges = np.arange(0, 4 * per + 1, per)
        got = interval_integrals(t, np.exp(t) * np.sin(3 * t), edges, rule)
        want = exact_f(t[edges[1:]]) - exact_f(t[edges[:-1]])
        errors.append(np.abs(got - want).max())
        widths.append(1.0 / (4 * per))
    return np.polyfit(np.log(widths), np.log(errors), 1)[0]


def test_trapezoid_is_second_order():
    assert slope("trapezoid", [4, 8, 16, 32, 64]) == pytest.approx(2.0, abs=0.05)


def test_simpson_is_fourth_order():
    assert slope("simpson", [2, 4, 8, 16, 32]) == pytest.approx(4.0, abs=0.1)


def test_unequal_intervals_and_vector_integrands_match_the_equal_path():
    t = np.linspace(0.0, 2.0, 13)
    values = np.stack([t, t**2], axis=1)
    got = interval_integrals(t, values, np.array([0, 4, 6, 12]), "trapezoid")
    want = [
        [np.trapezoid(v[a : b + 1], t[a : b + 1]) for v in values.T]
        for a, b in ((0, 4), (4, 6), (6, 12))
    ]
    np.testing.assert_allclose(got, want, rtol=1e-14)
    with pytest.raises(ValueError, match="unknown 'midpoint'"):
        interval_integrals(t, values, np.array([0, 12]), "midpoint")
