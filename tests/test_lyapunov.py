"""verify.lyapunov value by value: the delayed contraction path, the combined verdict, Theorem 4's
identity and conditions, and check_nonincreasing."""

import numpy as np
import pytest

from verify.lyapunov import (
    adaptive_lyapunov_identity,
    check_contraction,
    check_extremes_monotone,
    check_nonincreasing,
    check_sign_consensus_lyapunov,
    check_theorem4_conditions,
)

FULL = np.ones((2, 2), dtype=int)  # two agents that see each other: every window is complete


def halving_run(delay):
    """Two agents whose gap halves every second, sampled at the instants 0, 1, 2, 3, 4."""
    t = np.arange(5.0)
    gap = 0.5**t
    x = np.stack([gap / 2, -gap / 2], axis=1)[:, :, None]
    return t, x, t[:4], np.stack([FULL] * 4)


def test_delayed_contraction_reads_the_spread_over_the_delay_window():
    """With r = 1 the spread at t_k is the largest gap over [t_k - 1, t_k]: the gap at t_k - 1
    (or the initial gap before the start); a window k..k closes at the first instant >= t_{k+1}
    + r, so each factor is gap(t_{k+1}) / gap(t_k - 1) = 1/4, the first 1/2."""
    t, x, tk, mats = halving_run(1.0)
    v = check_contraction(t, x, tk, mats, delay_bound=1.0)
    assert v.holds
    assert v.witness["windows"] == 2 and v.witness["largest_factor"] == pytest.approx(0.5)
    assert v.witness["worst_window"] == [0, 1]
    plain = check_contraction(t, x, tk, mats)
    assert plain.witness["largest_factor"] == pytest.approx(0.5)  # gap(t_{k+1}) / gap(t_k)
    assert plain.witness["windows"] == 3


def test_the_combined_verdict_keeps_both_parts_and_names_the_first_failure():
    t, x, tk, mats = halving_run(0.0)
    both = check_sign_consensus_lyapunov(t, x, tk, mats)
    assert both.holds and both.condition == "Lyapunov decrease and contraction"
    assert set(both.witness) == {"monotone", "contraction"} and both.margin is None
    assert both.tolerance == pytest.approx(1e-9 * 1.5)
    assert both.message == "; ".join(
        [check_extremes_monotone(t, x).message, check_contraction(t, x, tk, mats).message]
    )
    assert both.no_margin.startswith("two conditions in different units")
    rising = x.copy()
    rising[2:, 0, 0] += 1.0
    fail = check_sign_consensus_lyapunov(t, rising, tk, mats)
    assert not fail.holds and fail.witness is None
    assert fail.counterexample["first_failure"] == "monotone"
    assert fail.counterexample["monotone"]["holds"] is False
    delayed = check_sign_consensus_lyapunov(t, x, tk, mats, delay_bound=1.0)
    assert delayed.witness["monotone"]["witness"]["delay_bound"] == 1.0
    assert delayed.witness["contraction"]["witness"]["windows"] == 2


def test_extremes_verdict_keys_and_time_of_the_first_rise():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    x = np.array([[1.0, 0.0], [0.9, 0.0], [1.2, 0.0], [1.0, 0.0]])
    v = check_extremes_monotone(t, x)
    assert v.counterexample == {
        "first_time": 2.0,
        "first_step": 1,
        "increase": pytest.approx(0.3),
    }
    assert v.message == "a maximum rose or a minimum fell by 0.3 at t = 2"
    ok = check_extremes_monotone(t[:2], x[:2])
    assert ok.witness == {"samples": 2, "delay_bound": 0.0}
    assert check_extremes_monotone(t[:2], x[:2], tolerance=0.0).holds
    same = check_extremes_monotone([0.0, 1.0], [[1.0, 0.0], [1.0, 0.0]], tolerance=0.0)
    assert same.holds and same.margin == 0.0  # no change is no rise


def test_theorem4_identity_names_its_case_and_its_remainder():
    sym = adaptive_lyapunov_identity(2, 1)
    assert sym.holds and sym.condition == (
        "Theorem 4 Lyapunov identity (52), N = 2, l = 1, symmetric L + B"
    )
    assert (sym.margin, sym.tolerance, sym.witness) == (0.0, 0.0, {"remainder": "0"})
    assert sym.message == "V' = a_0 X~^T (L+B) X~ identically"
    general = adaptive_lyapunov_identity(2, 1, symmetric=False)
    assert not general.holds and general.margin == -1.0 and general.witness is None
    assert general.condition.endswith("general (directed) L + B")
    assert "m01" in general.counterexample["remainder"]  # the cross terms of M - M^T
    assert general.message == "the identity fails: V' has cross terms in (L+B) - (L+B)^T"
    assert adaptive_lyapunov_identity(2).condition.startswith(
        "Theorem 4 Lyapunov identity (52), N = 2, l = 2,"
    )


def test_theorem4_conditions_messages_and_margins():
    ring = np.array([[1, 1, 0], [1, 1, 1], [0, 1, 1]])
    ok = check_theorem4_conditions(ring, [1.0, 0.0, 0.0])
    assert ok.holds and ok.condition == "Theorem 4 conditions" and ok.tolerance == 0.0
    assert ok.message == "connected, pinned, L + B symmetric positive definite"
    lam = float(np.linalg.eigvalsh(np.diag(ring.sum(1)) - ring + np.diag([1.0, 0, 0])).min())
    assert ok.margin == pytest.approx(lam) and ok.witness == {"smallest_eigenvalue": ok.margin}
    directed = check_theorem4_conditions([[1, 1, 0], [0, 1, 1], [0, 0, 1]], [0.0, 0.0, 1.0])
    assert not directed.holds and directed.margin is None
    assert directed.message == (
        "S is directed: L + B is not symmetric, so the identity (52) does not hold and "
        "Theorem 4's proof does not apply"
    )
    assert directed.no_margin == "structural conditions fail (" + directed.message + ")"
    apart = check_theorem4_conditions(np.eye(2), [1.0, 0.0])
    assert apart.counterexample["problems"] == [
        "S is not connected",
        "L + B is not positive definite",
    ]
    assert apart.margin is None  # a structural failure besides definiteness
    lost = check_theorem4_conditions(ring, [0.0, 0.0, 0.0])
    assert lost.message == "no agent sees the leader (B = 0)"
    assert lost.counterexample["problems"] == ["no agent sees the leader (B = 0)"]
    soft = check_theorem4_conditions(np.array([[1, 1], [1, 1]]), [1e-300, 0.0])
    assert soft.counterexample["problems"] == ["L + B is not positive definite"]
    assert soft.margin is not None and soft.margin <= 0 and soft.no_margin == ""
    both = check_theorem4_conditions(np.eye(2), [0.0, 0.0])
    assert both.message.startswith("S is not connected; no agent sees the leader (B = 0)")


def test_nonincreasing_keys_messages_and_boundary():
    v = check_nonincreasing([0.0, 1.0, 2.0], [3.0, 2.0, 1.0])
    assert v.holds and v.witness == {"samples": 3} and v.margin == 1.0
    assert v.tolerance == pytest.approx(1e-7 * 4)
    assert v.message == "never rose over 3 samples (3 -> 1)"
    up = check_nonincreasing([0.0, 1.0, 2.0], [3.0, 2.0, 2.5], name="J")
    assert not up.holds and up.condition == "J" and up.margin == pytest.approx(-0.5)
    assert up.counterexample == {"first_time": 2.0, "rise": pytest.approx(0.5)}
    assert up.message == "rose by 0.5 at t = 2"
    assert check_nonincreasing([0.0, 1.0], [1.0, 1.0], rtol=0.0).holds  # flat is not a rise
    single = check_nonincreasing([0.0], [1.0])  # one sample: nothing rose (it crashed on -inf)
    assert single.holds and single.margin == 0.0


def test_contraction_verdicts_field_by_field():
    # agent 1 hears agent 0 (each matrix alone is complete): the window of instant k is
    # [k, k], closed at the switching instant t_{k+1}; its factor is spread(t_{k+1}) /
    # spread(t_k).  Instant 2's window has no later instant to close it: 2 windows
    t, tk = [0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 2.0]
    mats = np.array([[[1, 0], [1, 1]]] * 3)
    halving = [[0.0, 1.0], [0.0, 0.5], [0.0, 0.25], [0.0, 0.125]]
    ok = check_contraction(t, halving, tk, mats)
    assert (ok.holds, ok.condition, ok.tolerance) == (
        True, "contraction of the spread (18)-(19)", 1e-9,
    )  # fmt: skip
    assert ok.margin == pytest.approx(0.5 - 1e-9, abs=1e-15)
    assert ok.witness == {
        "windows": 2, "largest_factor": 0.5, "skipped_at_consensus": 0, "spread_floor": 1e-9,
        "worst_window": [0, 0], "worst_factor": 0.5,
    }  # fmt: skip
    assert ok.counterexample is None
    assert ok.message == (
        "all 2 complete windows contract the spread by at least 1e-09 "
        "(worst: instants 0..0, factor 0.5)"
    )
    rising = [[0.0, 1.0], [0.0, 0.5], [0.0, 0.6], [0.0, 0.3]]
    bad = check_contraction(t, rising, tk, mats)
    assert (bad.holds, bad.condition, bad.tolerance, bad.witness) == (
        False, "contraction of the spread (18)-(19)", 1e-9, None,
    )  # fmt: skip
    assert bad.margin == pytest.approx(1 - 1e-9 - 1.2)
    assert bad.counterexample == {
        "first_instant": 1, "first_window": [1, 1], "factor": pytest.approx(1.2),
        "failing_windows": 1, "worst_window": [1, 1], "worst_factor": pytest.approx(1.2),
    }  # fmt: skip
    assert bad.message == (
        "no contraction over the complete window of instants 1..1: spread factor 1.2 > "
        "1 - 1e-09 (1 of 2 windows; worst: instants 1..1, factor 1.2)"
    )
    strict = check_contraction(t, halving, tk, mats, rtol=0.6)  # 0.5 > 1 - 0.6
    assert strict.holds is False and strict.tolerance == 0.6
    assert strict.counterexample["failing_windows"] == 2
    still = check_contraction(t, [[0.0, 0.0]] * 4, tk, mats)
    assert (still.holds, still.margin, still.tolerance, still.witness) == (False, None, 1e-9, None)
    assert still.condition == "contraction of the spread (18)-(19)"
    assert still.counterexample == {"first_window": None, "reason": "no complete window to check"}
    assert still.message == "no complete window with a spread above the floor: nothing was checked"
    assert still.no_margin == "nothing was checked"


def test_windows_starting_below_the_given_spread_floor_are_at_consensus():
    t, tk = [0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 2.0]
    mats = np.array([[[1, 0], [1, 1]]] * 3)
    halving = [[0.0, 1.0], [0.0, 0.5], [0.0, 0.25], [0.0, 0.125]]
    v = check_contraction(t, halving, tk, mats, spread_floor=0.6)  # instant 1 starts at 0.5
    assert v.holds and v.witness["windows"] == 1 and v.witness["skipped_at_consensus"] == 1
    assert v.witness["spread_floor"] == 0.6
