import dataclasses
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from optcoord.consensus.bounds import CASES, snap_ties, theorem_bounds
from optcoord.consensus.gains import (
    INFEASIBLE,
    OBJECTIVES,
    OPTIMAL,
    GainSettings,
    GainSynthesizer,
)
from optcoord.model.network import SwitchingSequence
from verify.gain_conditions import check_gain_conditions


def reference_bound(x_l, values, denominator):
    """Theorem 1/2 as written in the report, for one agent and one coordinate."""
    hi, lo = max(values), min(values)
    if x_l == hi == lo:
        return math.inf
    if x_l >= hi:
        return (x_l - lo) / denominator
    if x_l <= lo:
        return (hi - x_l) / denominator
    return min(hi - x_l, x_l - lo) / denominator


@st.composite
def instances(draw, max_agents=7, dims=(1, 2)):
    n = draw(st.integers(2, max_agents))
    dim = draw(st.sampled_from(dims))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    mats = []
    for _ in range(draw(st.integers(1, 3))):
        m = (rng.random((n, n)) < draw(st.floats(0.2, 0.9))).astype(int)
        np.fill_diagonal(m, 1)
        mats.append(m)
    # values on a coarse grid so that ties (cases 1-3 with equality) occur often
    x = rng.integers(-3, 4, size=(n, dim)) / 4.0
    dwell = float(rng.uniform(0.05, 0.5))
    return mats, x, dwell, rng


@settings(max_examples=150, deadline=None)
@given(instances())
def test_bounds_match_the_reports_cases(inst):
    mats, x, dwell, _ = inst
    links = mats[0].astype(bool) & ~np.eye(len(x), dtype=bool)
    seen = np.broadcast_to(x[None], (len(x), *x.shape))
    bound, _ = theorem_bounds(x, seen, links, dwell)
    for l in range(len(x)):
        nb = np.flatnonzero(links[l])
        if nb.size == 0:
            assert bound[l] == 0.0
            continue
        per = [reference_bound(x[l, d], x[nb, d], dwell) for d in range(x.shape[1])]
        assert bound[l] == pytest.approx(min(per), rel=1e-12)


@settings(max_examples=150, deadline=None)
@given(instances())
def test_cases_match_the_reports_table(inst):
    """The case per coordinate, against the table written out in the test, as int8; an agent
    without neighbours is case 0 in every coordinate."""
    mats, x, dwell, _ = inst
    links = mats[0].astype(bool) & ~np.eye(len(x), dtype=bool)
    seen = np.broadcast_to(x[None], (len(x), *x.shape))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no 0/0 or inf - inf reaches the user
        _, cases = theorem_bounds(x, seen, links, dwell)
    assert cases.dtype == np.int8 and cases.shape == x.shape
    for l in range(len(x)):
        nb = np.flatnonzero(links[l])
        for d in range(x.shape[1]):
            if nb.size == 0:
                want = 0
            else:
                hi, lo, v = x[nb, d].max(), x[nb, d].min(), x[l, d]
                want = 1 if v == hi == lo else 2 if v >= hi else 3 if v <= lo else 4
            assert cases[l, d] == want, CASES[want]


def test_snap_ties_uses_the_scale_one_plus_the_largest_state():
    """Within ``tolerance * (1 + max|x|)``, inclusive, a neighbour's value is the agent's own."""
    x = np.array([[3.0], [-1.0]])
    tol = 2.0**-10  # scale 4 * 2**-10 = 2**-8, exact in binary
    step = 2.0**-8
    seen = np.array(
        [
            [[3.0], [3.0 + step]],  # exactly at the scale: snapped
            [[-1.0 + 1.25 * step], [-1.0 - 0.75 * step]],  # above the scale, below it
        ]
    )
    snapped = snap_ties(x, seen, tol)
    assert snapped[0, 1, 0] == 3.0
    assert snapped[1, 0, 0] == seen[1, 0, 0] and snapped[1, 1, 0] == -1.0
    assert snap_ties(np.zeros((1, 1)), np.full((1, 1, 1), 0.9e-3), 1e-3)[0, 0, 0] == 0.0
    assert snap_ties(np.zeros((1, 1)), np.full((1, 1, 1), 1.1e-3), 1e-3)[0, 0, 0] == 1.1e-3


@settings(max_examples=100, deadline=None)
@given(instances(), st.sampled_from(["balanced", "fastest"]))
def test_closed_form_equals_the_lp_optimum(inst, objective):
    mats, x, dwell, rng = inst
    n = len(x)
    options = {
        "objective": objective,
        "margin": 0.1,
        "link_weights": rng.uniform(0.5, 2.0, (n, n)),
        "link_cap": rng.choice([np.inf, 0.8, 3.0], size=(n, n)),
        "link_lower": rng.choice([0.0, 0.01], size=(n, n)),
    }
    seq = SwitchingSequence(mats, dwell)
    closed = GainSynthesizer(seq, settings=GainSettings(**options)).synthesize(0, 0.0, x)
    lp = GainSynthesizer(seq, settings=GainSettings(method="lp", **options)).synthesize(0, 0.0, x)
    assert closed.status == lp.status
    if closed.status != OPTIMAL:
        return
    links = mats[0].astype(bool) & ~np.eye(n, dtype=bool)
    w = options["link_weights"]
    for a in (closed.alpha, lp.alpha):  # both feasible
        assert np.all(a >= -1e-9) and np.all(a[~links] == 0)
        assert np.all(a.sum(axis=1) <= closed.budget + 1e-7)
    if objective == "fastest":
        assert (w * closed.alpha).sum() == pytest.approx((w * lp.alpha).sum(), rel=1e-6, abs=1e-8)
    else:
        for l in np.flatnonzero(links.any(axis=1)):
            mask, weights = links[l], w[l, links[l]]
            got, want = (closed.alpha[l, mask] / weights).min(), (lp.alpha[l, mask] / weights).min()
            assert got == pytest.approx(want, rel=1e-6, abs=1e-8)


@settings(max_examples=80, deadline=None)
@given(instances(), st.sampled_from([np.inf, 0.05, 0.8]), st.sampled_from([0.0, 0.01]))
def test_uniform_links_get_the_water_filling_and_lp_optimum(inst, cap, lower):
    # one cap, one lower bound and one weight for every link: the fast equal-share path, checked
    # against the general water-filling kernel (fed the same values as matrices) and the LP
    mats, x, dwell, _ = inst
    n = len(x)
    seq = SwitchingSequence(mats, dwell)
    scalar = GainSettings(link_cap=cap, link_lower=lower, margin=0.1)
    fast = GainSynthesizer(seq, settings=scalar).synthesize(0, 0.0, x)
    as_matrix = GainSettings(link_cap=np.full((n, n), cap), link_lower=np.full((n, n), lower))
    general = GainSynthesizer(seq, settings=dataclasses.replace(as_matrix, margin=0.1))
    kernel = general.synthesize(0, 0.0, x)
    lp = GainSynthesizer(seq, settings=dataclasses.replace(scalar, method="lp"))
    solved = lp.synthesize(0, 0.0, x)
    assert fast.status == kernel.status == solved.status
    if fast.status != OPTIMAL:
        return
    np.testing.assert_allclose(fast.alpha, kernel.alpha, rtol=1e-12, atol=1e-15)
    links = mats[0].astype(bool) & ~np.eye(n, dtype=bool)
    for l in np.flatnonzero(links.any(axis=1)):
        got, want = fast.alpha[l, links[l]].min(), solved.alpha[l, links[l]].min()
        assert got == pytest.approx(want, rel=1e-6, abs=1e-8)


@settings(max_examples=120, deadline=None)
@given(
    instances(),
    st.sampled_from([o for o in OBJECTIVES if o != "standard"]),
    st.sampled_from([1, 2]),
)
def test_every_objective_passes_the_independent_checker(inst, objective, theorem):
    mats, x_now, dwell, rng = inst
    n, dim = x_now.shape
    tau = rng.uniform(0.0, 0.3, (n, n)) if theorem == 2 else np.zeros((n, n))
    np.fill_diagonal(tau, 0.0)
    # a history: samples at t = 0, 0.5, 1.0; the instant is t_k = 1.0
    t = np.array([0.0, 0.5, 1.0])
    x = np.stack([rng.integers(-3, 4, size=(n, dim)) / 4.0, rng.normal(size=(n, dim)), x_now])
    seq = SwitchingSequence(mats, dwell, delay=tau)
    seen = np.empty((n, n, dim))
    for l in range(n):
        for j in range(n):
            seen[l, j] = [np.interp(1.0 - tau[l, j], t, x[:, j, d]) for d in range(dim)]
    synth = GainSynthesizer(seq, theorem=theorem, settings=GainSettings(objective=objective))
    result = synth.synthesize(0, 1.0, x_now, seen)
    assert result.status == OPTIMAL
    verdict = check_gain_conditions(
        t, x, [1.0], [mats[0]], [result.alpha], dwell_upper=dwell, delay=tau, theorem=theorem
    )
    assert verdict.holds, verdict.message


@settings(max_examples=80, deadline=None)
@given(instances(dims=(1,)), st.floats(1e-12, 1e-3), st.booleans())
def test_checker_catches_any_excess(inst, excess, exactly):
    mats, x, dwell, _ = inst
    seq = SwitchingSequence(mats, dwell)
    result = GainSynthesizer(seq).synthesize(0, 0.0, x)
    finite = np.flatnonzero(np.isfinite(result.bound) & (result.bound > 0))
    if finite.size == 0:
        return
    l = int(finite[0])
    alpha = result.alpha.copy()
    alpha[l] = 0.0  # the whole total on one link, so the sum is exactly the value set
    alpha[l, np.flatnonzero(mats[0][l] * (np.arange(len(x)) != l))[0]] = result.bound[l] * (
        1.0 if exactly else 1.0 + excess
    )
    verdict = check_gain_conditions([0.0], x[None], [0.0], [mats[0]], [alpha], dwell_upper=dwell)
    assert not verdict.holds
    assert verdict.counterexample["first_agent"] <= l
    assert verdict.margin <= 0.0


def test_checker_flags_gains_off_links_and_negative_gains():
    s = np.array([[1, 0], [1, 1]])
    x = np.array([[[0.0], [1.0]]])
    ok = check_gain_conditions([0.0], x, [0.0], [s], [[[0, 0], [1.0, 0]]], dwell_upper=0.5)
    assert ok.holds  # agent 1 is above its only neighbour: bound (1 - 0) / 0.5 = 2
    off = check_gain_conditions([0.0], x, [0.0], [s], [[[0, 0.1], [1.0, 0]]], dwell_upper=0.5)
    assert not off.holds and "absent" in off.counterexample["reason"]
    neg = check_gain_conditions([0.0], x, [0.0], [s], [[[0, 0], [-1.0, 0]]], dwell_upper=0.5)
    assert not neg.holds and "negative" in neg.counterexample["reason"]
    equal = np.array([[[1.0], [1.0]]])
    zero = check_gain_conditions([0.0], equal, [0.0], [s], [[[0, 0], [0.0, 0]]], dwell_upper=0.5)
    assert not zero.holds and "case 1" in zero.counterexample["reason"]


def test_formulas_11_and_12():
    s = np.array([[1, 1, 1], [0, 1, 0], [0, 1, 1]])
    seq = SwitchingSequence([s], 0.2)
    x = np.array([0.5, 0.0, 1.0])
    std = GainSynthesizer(seq, settings=GainSettings(objective="standard")).synthesize(0, 0, x)
    np.testing.assert_allclose(std.alpha, [[0, 1 / 3, 1 / 3], [0, 0, 0], [0, 0.5, 0]])
    rep = GainSynthesizer(seq, settings=GainSettings(objective="report")).synthesize(0, 0, x)
    # agent 0 between 0 and 1: bound min(0.5, 0.5) / 0.2 = 2.5, shared by |N| + 1 = 3
    np.testing.assert_allclose(rep.alpha[0], [0, 2.5 / 3, 2.5 / 3])
    # agent 2 above its neighbour 1: bound (1 - 0) / 0.2 = 5, over |N| + 1 = 2
    np.testing.assert_allclose(rep.alpha[2], [0, 2.5, 0])


def test_case_1_gets_equal_gain_and_u_max_caps():
    s = np.array([[1, 1], [1, 1]])
    seq = SwitchingSequence([s], 0.1)
    res = GainSynthesizer(seq, settings=GainSettings(equal_gain=0.7)).synthesize(0, 0, [2.0, 2.0])
    np.testing.assert_allclose(res.alpha, [[0, 0.7], [0.7, 0]])
    capped = GainSynthesizer(seq, settings=GainSettings(u_max=0.05)).synthesize(0, 0, [0.0, 1.0])
    np.testing.assert_allclose(capped.alpha.sum(axis=1), [0.05, 0.05])


def test_infeasible_instant_names_agent_instant_and_numbers():
    s = np.array([[1, 1], [0, 1]])
    seq = SwitchingSequence([s], 0.1, periodic=True)
    synth = GainSynthesizer(seq, settings=GainSettings(link_lower=5.0))
    res = synth.synthesize(3, 0.3, [0.0, 0.2])
    assert res.status == INFEASIBLE and not res.success and res.agent == 0
    # bound (0.2 - 0) / 0.1 = 2; (1 - 0.05) * 2 = 1.9 < 5
    assert "instant 3" in res.message and "agent 0" in res.message
    assert "5" in res.message and "1.9" in res.message


def test_vector_states_satisfy_every_coordinate():
    s = np.array([[1, 1, 1], [1, 1, 0], [0, 1, 1]])
    seq = SwitchingSequence([s], 0.5)
    x = np.array([[0.0, 1.0], [0.4, 0.0], [-1.0, 0.1]])
    res = GainSynthesizer(seq).synthesize(0, 0.0, x)
    for d in range(2):
        v = check_gain_conditions([0.0], x[None, :, d], [0.0], [s], [res.alpha], dwell_upper=0.5)
        assert v.holds
    # agent 0: coordinate 0 between (bound 0.4/0.5 -> min(0.4, 1) = 0.8), coordinate 1 above
    # (bound (1 - 0) / 0.5 = 2): the vector bound is 0.8
    assert res.bound[0] == pytest.approx(0.8)


def test_lp_is_built_once_and_is_dpp():
    rng = np.random.default_rng(0)
    mats = []
    for _ in range(4):
        m = (rng.random((6, 6)) < 0.5).astype(int)
        np.fill_diagonal(m, 1)
        mats.append(m)
    synth = GainSynthesizer(
        SwitchingSequence(mats, 0.1, periodic=True), settings=GainSettings(method="lp")
    )
    synth.synthesize(0, 0.0, rng.normal(size=6))
    first = synth._lps[0]
    assert first.problem.is_dcp(dpp=True)
    for k in range(1, 9):
        assert synth.synthesize(k, 0.1 * k, rng.normal(size=6)).success
    assert synth._lps[0] is first and sorted(synth._lps) == [0, 1, 2, 3]  # one per matrix


@pytest.mark.parametrize(
    ("options", "fragment"),
    [
        ({"objective": "slowest"}, "objective"),
        ({"margin": 0.0}, "margin"),
        ({"margin": 1.0}, "margin"),
        ({"equal_gain": -1.0}, "equal_gain"),
        ({"u_max": 0.0}, "u_max"),
        ({"method": "simplex"}, "method"),
        ({"method": "lp", "objective": "report"}, "formula"),
    ],
)
def test_settings_are_validated(options, fragment):
    with pytest.raises(ValueError, match=fragment):
        GainSettings(**options)


def test_every_objective_name_runs():
    seq = SwitchingSequence([np.array([[1, 1], [1, 1]])], 0.1)
    for name in OBJECTIVES:
        assert (
            GainSynthesizer(seq, settings=GainSettings(objective=name))
            .synthesize(0, 0.0, [0.0, 1.0])
            .success
        )
