"""On-policy evaluation on a record against python-control: the value of the recorded policy
is the Lyapunov solution, its improvement the Kleinman step; a probed record is reported as
not on-policy."""

import control
import numpy as np
import pytest
from test_off_policy import K0, A, B, linear_policy, record_of

from optcoord.model.agents import AgentModel
from optcoord.model.records import Record
from optcoord.optimal.bases import make_basis
from optcoord.optimal.from_data.off_policy import OffPolicySettings
from optcoord.optimal.from_data.record_evaluation import evaluate_on_policy
from optcoord.optimal.network_ocp import NetworkOCP


def problem():
    ocp = NetworkOCP.build(
        [AgentModel.linear(A, B)], [[1]], q=1.0, r=1.0, pinning=[1.0], leader=[0.0, 0.0]
    )
    return ocp, [make_basis("quadratic", 0, [], 2, pinned=1.0)]


def two_episodes(amplitude):
    """Two episodes from states off the closed loop's eigenvectors (one would give rank 1)."""
    parts = [
        record_of(A, [B], [K0], x0, amplitude=amplitude, horizon=4.0)
        for x0 in ([1.0, 0.5], [-0.3, 1.0])
    ]
    t = np.concatenate([p.t for p in parts])
    return Record.from_arrays(
        t,
        np.concatenate([p.x for p in parts]),
        np.concatenate([p.u for p in parts]),
        episode=np.repeat([0, 1], [parts[0].t.size, parts[1].t.size]),
    )


def test_the_recorded_policy_is_evaluated_and_improved_as_kleinman_does():
    ocp, bases = problem()
    result = evaluate_on_policy(
        two_episodes(0.0), ocp, bases, [linear_policy(K0)], OffPolicySettings(quadrature="simpson")
    )
    assert result.success, result.message
    a_cl = A - B @ K0
    p = control.lyap(a_cl.T, np.eye(2) + K0.T @ K0)  # A_cl^T P + P A_cl + Q + K^T R K = 0
    np.testing.assert_allclose(result.theta[0], [p[0, 0], 2 * p[0, 1], p[1, 1]], rtol=1e-7)
    improved = result.improved[0][0]
    gain = [-float(improved.coeff(s)) for s in bases[0].symbols()[:2]]
    np.testing.assert_allclose(gain, (B.T @ p)[0], rtol=1e-6)  # K+ = R^-1 B^T P


def test_a_probed_record_is_not_on_policy():
    ocp, bases = problem()
    result = evaluate_on_policy(two_episodes(0.5), ocp, bases, [linear_policy(K0)])
    assert result.status == "not_on_policy" and not result.success
    assert "agent 0: the record was not made by the policy being evaluated" in result.message
    assert result.diagnostics[0]["policy_difference"] > 0.1


def test_one_trajectory_on_an_eigenvector_loses_excitation():
    ocp, bases = problem()
    rec = record_of(A, [B], [K0], [1.0, -1.0], amplitude=0.0, horizon=3.0)  # (1, -1): eigenvector
    result = evaluate_on_policy(rec, ocp, bases, [linear_policy(K0)])
    assert result.status == "excitation_lost" and "rank 1 of 3" in result.message
    assert result.diagnostics[0]["rank"] == 1


def test_the_improvement_needs_g():
    _, bases = problem()
    blind = NetworkOCP.build(
        [AgentModel.unknown(["p", "v"], ["u"])], [[1]], pinning=[1.0], leader=[0.0, 0.0]
    )
    with pytest.raises(ValueError, match="dynamics are unknown"):
        evaluate_on_policy(two_episodes(0.0), blind, bases, [linear_policy(K0)])
