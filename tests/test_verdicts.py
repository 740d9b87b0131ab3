"""Verdicts carry honest numbers: finite margins or a reason; tolerances that are stated."""

import json

import numpy as np
import pytest
from problems import SEQUENCE_5

from verify.lyapunov import check_contraction
from verify.verdict import Verdict


def test_a_margin_is_finite_or_absent_with_a_reason():
    ok = Verdict("c", True, 0.5, 0.0, {}, None, "fine")
    assert ok.to_dict()["margin"] == 0.5 and ok.to_dict()["no_margin"] is None
    absent = Verdict("c", False, None, 0.0, None, {}, "nothing checked", no_margin="nothing")
    assert absent.to_dict()["margin"] is None and absent.to_dict()["no_margin"] == "nothing"
    for bad in (float("nan"), float("inf"), -float("inf")):
        with pytest.raises(ValueError, match="finite"):
            Verdict("c", False, bad, 0.0, None, {}, "m")
    with pytest.raises(ValueError, match="say why"):
        Verdict("c", False, None, 0.0, None, {}, "m")
    with pytest.raises(ValueError, match="below -tolerance"):
        Verdict("c", True, -0.1, 0.01, {}, None, "m")
    Verdict("c", True, -0.001, 0.01, {}, None, "m")  # within tolerance: allowed
    assert "nan" not in json.dumps(absent.to_dict()).lower()


def _geometric(factor, instants=4):
    """Two agents, S = [[1, 0], [1, 1]] (complete alone): the spread times `factor` per dwell."""
    t = np.arange(instants + 1, dtype=float)
    x = np.stack([np.zeros(t.size), factor ** np.arange(t.size)], axis=1)
    mats = np.array([[[1, 0], [1, 1]]] * instants)
    return t, x, t[:-1], mats


@pytest.mark.parametrize("factor", [1.0 + 1e-15, 1.0, 1.0 - 1e-15, 1.0 - 1e-10])
def test_a_factor_within_the_tolerance_of_one_is_no_contraction(factor):
    v = check_contraction(*_geometric(factor))
    assert not v.holds and v.tolerance == 1e-9
    assert v.counterexample["first_window"] == [0, 0]
    assert v.counterexample["worst_factor"] == pytest.approx(factor, rel=1e-12)
    assert v.margin == pytest.approx(1 - 1e-9 - factor, abs=1e-15)


def test_contraction_names_the_worst_window():
    t, x, tk, mats = _geometric(0.5)
    x[3, 1] = x[2, 1] * 0.9  # the window 2..2 contracts least
    x[4, 1] = x[3, 1] * 0.5
    v = check_contraction(t, x, tk, mats)
    assert v.holds and v.witness["windows"] == 3  # the last window has no closing instant
    assert v.witness["worst_window"] == [2, 2]
    assert v.witness["worst_factor"] == pytest.approx(0.9, rel=1e-12)
    assert v.margin == pytest.approx(1 - 1e-9 - 0.9, rel=1e-12)
    loose = check_contraction(t, x, tk, mats, rtol=0.2)  # demand 20 % per window: fails there
    assert not loose.holds and loose.counterexample["first_window"] == [2, 2]


def test_example_1_standard_gains_fail_contraction_robustly():
    from optcoord.consensus.gains import GainSettings, GainSynthesizer
    from optcoord.consensus.simulation import simulate_event_driven
    from optcoord.model.network import SwitchingSequence

    s5 = SEQUENCE_5
    seq = SwitchingSequence(s5, 0.1, periodic=True)
    synth = GainSynthesizer(seq, settings=GainSettings(objective="standard"))
    traj = simulate_event_driven(seq, [0.01, -0.01, 0.1], synth, horizon=3.0)
    mats = np.array([s5[i] for i in traj.matrix_index])
    v = check_contraction(traj.t, traj.x, traj.switch_times, mats)
    # the factors are 1 up to rounding: the verdict no longer rests on a last digit
    assert not v.holds and abs(v.counterexample["worst_factor"] - 1.0) < 1e-12
    assert v.margin == pytest.approx(-1e-9, abs=1e-12)
