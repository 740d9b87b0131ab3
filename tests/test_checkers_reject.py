"""Every checker in verify/ rejects a counterexample built for it, and names it (STYLE 13).

REJECTS maps each public checker to a function that builds a case the checker must reject,
runs it, and checks what the verdict names.  The meta-test fails when a checker is added to
verify/ without an entry here.
"""

import importlib
import inspect
import pkgutil

import numpy as np
import pytest
from problems import SEQUENCE_5

import verify
from verify.verdict import Verdict

S5 = SEQUENCE_5


def _check_sequence():
    from verify.completeness import check_sequence

    v = check_sequence(S5, window=1, periodic=True)  # one matrix alone is never complete
    assert v.counterexample["first_failing_window"] == {"start": 0, "matrices": [0]}
    # in S(t_0) agent 1 hears agent 0; agents 0 and 2 hear nobody: two source groups
    assert [g.tolist() for g in v.counterexample["groups"]] == [[0], [2]]
    return v


def _check_matrix():
    from verify.completeness import check_matrix

    v = check_matrix([[1, 0], [0, 1]])  # two agents that hear nobody
    assert sorted(g[0] for g in v.counterexample["groups"]) == [0, 1]
    return v


def _check_gain_conditions():
    from verify.gain_conditions import check_gain_conditions

    # agent 1 at 0 below agent 0 at 1, dwell 1: the bound is (1 - 0) / 1 = 1; it uses 1.2
    v = check_gain_conditions(
        [0.0, 1.0],
        [[1.0, 0.0], [1.0, 1.0]],
        [0.0],
        [[[1, 0], [1, 1]]],
        [[[0, 0], [1.2, 0]]],
        dwell_upper=1.0,
        theorem=1,
    )
    c = v.counterexample
    assert (c["first_instant"], c["first_agent"]) == (0, 1)
    assert c["bound"] == pytest.approx(1.0) and c["total"] == pytest.approx(1.2)
    assert v.margin == pytest.approx(-0.2)
    return v


def _check_extremes_monotone():
    from verify.lyapunov import check_extremes_monotone

    v = check_extremes_monotone([0.0, 1.0, 2.0], [[0.0, 1.0], [0.0, 1.0], [0.0, 1.5]])
    assert v.counterexample["first_step"] == 1 and v.counterexample["increase"] == 0.5
    return v


def _check_contraction():
    from verify.lyapunov import check_contraction

    t = np.arange(4.0)
    x = np.stack([np.zeros(4), np.ones(4)], axis=1)  # the spread never shrinks
    v = check_contraction(t, x, t[:-1], np.array([[[1, 0], [1, 1]]] * 3))
    assert v.counterexample["first_window"] == [0, 0] and v.counterexample["factor"] == 1.0
    return v


def _check_sign_consensus_lyapunov():
    from verify.lyapunov import check_sign_consensus_lyapunov

    t = np.arange(4.0)
    x = np.stack([np.zeros(4), np.ones(4)], axis=1)
    v = check_sign_consensus_lyapunov(t, x, t[:-1], np.array([[[1, 0], [1, 1]]] * 3))
    assert v.counterexample["first_failure"] == "contraction"
    return v


def _check_theorem4_conditions():
    from verify.lyapunov import check_theorem4_conditions

    v = check_theorem4_conditions([[1, 1, 0], [0, 1, 1], [1, 0, 1]], [1.0, 0.0, 0.0])
    assert any("directed" in p for p in v.counterexample["problems"])
    return v


def _check_nonincreasing():
    from verify.lyapunov import check_nonincreasing

    v = check_nonincreasing([0.0, 1.0, 2.0], [3.0, 2.0, 2.5])
    assert v.counterexample["first_time"] == 2.0 and v.counterexample["rise"] == 0.5
    return v


def _no_rise():
    from verify.verdict import no_rise

    # a rise of 0.25 just above the tolerance 0.2499 (the first rise, at t = 1, is reported)
    v = no_rise("f non-increasing", [0.0, 1.0, 2.0, 3.0], [1.0, 1.25, 1.0, 2.0], 0.2499)
    assert v.counterexample == {"first_time": 1.0, "rise": 0.25}
    assert v.message == "rose by 0.25 at t = 1"
    return v


def _adaptive_lyapunov_identity():
    from verify.lyapunov import adaptive_lyapunov_identity

    v = adaptive_lyapunov_identity(2, symmetric=False)  # (52) needs L + B symmetric
    assert v.counterexample["remainder"] != "0"
    return v


def _compare_iterates():
    from optcoord.model.agents import preset
    from optcoord.optimal.bases import make_basis
    from optcoord.optimal.network_ocp import NetworkOCP
    from optcoord.optimal.oracles.references import basis_data, problem_data
    from verify.optimality import compare_iterates

    ocp = NetworkOCP.build([preset("single_integrator")], [[1]], q=2.0, r=0.5, pinning=[1.0])
    basis = [make_basis("quadratic", 0, [], 1, pinned=1.0)]
    ref = {"best_response": 0.64, "status": "Solve_Succeeded", "best_response_tail": 0.0}
    # theta = 2: u = -4 x, actual cost (2 + 0.5 * 16) / 8 * 0.64 = 0.8 against the optimum 0.64
    c = compare_iterates(
        problem_data(ocp), basis_data(basis), [[[2.0]]], [[0.8]], [ref], horizon=30
    )
    v = c.nash_gap
    assert v.counterexample["gap"] == pytest.approx(0.16, rel=1e-7)
    return v


def _check_observer_gains():
    from verify.observers import check_observer_gains

    v = check_observer_gains([[0, 0], [0.1, 0]], [0.3, 0], [True, False], 0.2)
    assert v.counterexample["agent"] == 1 and v.counterexample["total"] == pytest.approx(0.1)
    return v


def _check_cost_nonincreasing():
    from verify.coverage import check_cost_nonincreasing

    square = [[0, 0], [4, 0], [4, 4], [0, 4]]
    v = check_cost_nonincreasing([0, 1], [[[2.0, 2.0]], [[1.0, 2.0]]], square)
    assert v.counterexample["rise"] == pytest.approx(8.0)
    return v


def _check_centroidal():
    from verify.coverage import check_centroidal

    v = check_centroidal([[0.5, 0.5]], [[0, 0], [4, 0], [4, 4], [0, 4]], tolerance=1e-3)
    np.testing.assert_allclose(v.counterexample["centroid"], [2.0, 2.0])
    return v


def _check_run_consistency():
    from verify.run_consistency import check_run_consistency

    v = check_run_consistency(
        [0.0, 0.5],
        [[0.0, -0.5], [0.0, 0.5]],
        [0.0],
        [[[0, 0], [1, 0]]],
        schedule=[0.0],
        initial=[0.0, -0.5],
    )
    assert v.counterexample["first_failure"] == "solution"
    assert v.counterexample["velocity"] == pytest.approx(2.0)
    return v


def _check_tied_extremes():
    from verify.filippov import check_tied_extremes

    # agents 0, 1, 2 tied at the minimum on a directed cycle, 0 pulled up by agent 3 (gain
    # 0.1): their common Filippov velocities are [-0.3, 11/30], so a genuine solution lowers
    # the minimum, although this run keeps it
    alpha = np.zeros((4, 4))
    alpha[0, 2] = alpha[1, 0] = alpha[2, 1] = alpha[3, 0] = 1.0
    alpha[0, 3] = 0.1
    t, x = [0.0, 1.0], [[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]]
    v = check_tied_extremes(t, x, [0.0], [alpha])
    assert v.counterexample["agents"] == [0, 1, 2] and v.counterexample["extreme"] == "minimum"
    assert v.counterexample["range"] == pytest.approx([-0.3, 11 / 30])
    return v


def _check_shape():
    from verify.formation import check_shape

    # a unit square's offsets, the third robot 0.3 off its corner: the residuals about their
    # mean are 0.075 for three robots and 0.225 for the third
    square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    v = check_shape([[5, 5], [6, 5], [6.3, 6], [5, 6]], square, 0.0, tolerance=0.1)
    assert v.counterexample["shape_error"] == pytest.approx(0.225, abs=1e-12)
    assert v.margin == pytest.approx(0.1 - 0.225, abs=1e-12)
    return v


def _check_separation():
    from verify.formation import check_separation

    t = [0.0, 1.0, 2.0]
    p = [[[0, 0], [1, 0], [0, 3]], [[0, 0], [0.5, 0], [0, 3]], [[0, 0], [0.1, 0], [0, 3]]]
    v = check_separation(t, p, distance=0.11)
    assert v.counterexample == {"time": 2.0, "robots": [0, 1], "distance": pytest.approx(0.1)}
    return v


def _check_testbed_report():
    from verify.testbed import check_testbed_report

    text = (
        "Your simulation will take approximately 10 real seconds when deployed on the "
        "Robotarium.\n\t Simulation had 4 iteration(s) robots were outside the boundaries."
    )
    v = check_testbed_report(text)
    assert v.counterexample == {"seconds": 10, "actuator": 0, "collision": 0, "boundary": 4}
    return v


def _check_close_to():
    from verify.testbed import check_close_to

    v = check_close_to("end", 1.05, 1.0, rtol=0.02)
    assert v.counterexample["difference"] == pytest.approx(0.05)
    assert v.margin == pytest.approx(0.02 - 0.05)
    return v


REJECTS = {
    "verify.formation.check_shape": _check_shape,
    "verify.formation.check_separation": _check_separation,
    "verify.testbed.check_testbed_report": _check_testbed_report,
    "verify.testbed.check_close_to": _check_close_to,
    "verify.filippov.check_tied_extremes": _check_tied_extremes,
    "verify.completeness.check_sequence": _check_sequence,
    "verify.completeness.check_matrix": _check_matrix,
    "verify.gain_conditions.check_gain_conditions": _check_gain_conditions,
    "verify.lyapunov.check_extremes_monotone": _check_extremes_monotone,
    "verify.lyapunov.check_contraction": _check_contraction,
    "verify.lyapunov.check_sign_consensus_lyapunov": _check_sign_consensus_lyapunov,
    "verify.lyapunov.check_theorem4_conditions": _check_theorem4_conditions,
    "verify.lyapunov.check_nonincreasing": _check_nonincreasing,
    "verify.verdict.no_rise": _no_rise,
    "verify.lyapunov.adaptive_lyapunov_identity": _adaptive_lyapunov_identity,
    "verify.optimality.compare_iterates": _compare_iterates,
    "verify.observers.check_observer_gains": _check_observer_gains,
    "verify.coverage.check_cost_nonincreasing": _check_cost_nonincreasing,
    "verify.coverage.check_centroidal": _check_centroidal,
    "verify.run_consistency.check_run_consistency": _check_run_consistency,
}


@pytest.mark.parametrize("name", sorted(REJECTS))
def test_the_checker_rejects_its_counterexample(name):
    v = REJECTS[name]()
    assert isinstance(v, Verdict) and v.holds is False and v.counterexample
    assert v.witness is None
    assert v.margin is None or v.margin <= 0  # violated: never a positive margin


def _public_checkers():
    """Every public function of verify/ that returns a Verdict (or a comparison of verdicts)."""
    found = set()
    for info in pkgutil.iter_modules(verify.__path__):
        module = importlib.import_module(f"verify.{info.name}")
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name)
            if not inspect.isfunction(obj):
                continue
            returns = str(inspect.signature(obj).return_annotation)
            if "Verdict" in returns or "OptimalityComparison" in returns:
                found.add(f"verify.{info.name}.{name}")
    return found


def test_every_checker_has_a_counterexample():
    checkers = _public_checkers()
    assert len(checkers) >= 14
    assert checkers == set(REJECTS)
