import numpy as np
import pytest

from optcoord.apps.adaptive import AdaptiveTracking
from optcoord.errors import DimensionError
from verify.lyapunov import (
    adaptive_lyapunov_identity,
    check_nonincreasing,
    check_theorem4_conditions,
)

S = [[1, 1, 0], [1, 1, 1], [0, 1, 1]]


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_lyapunov_identity_52_holds_for_symmetric_l_plus_b(n):
    assert adaptive_lyapunov_identity(n).holds


def test_lyapunov_identity_fails_for_a_directed_topology():
    v = adaptive_lyapunov_identity(3, symmetric=False)
    assert not v.holds and "m01" in v.counterexample["remainder"]


def test_theorem_4_conditions():
    assert check_theorem4_conditions(S, [1, 0, 0]).holds
    assert (
        "directed"
        in check_theorem4_conditions([[1, 1, 0], [0, 1, 1], [1, 0, 1]], [1, 0, 0]).message
    )
    assert "B = 0" in check_theorem4_conditions(S, [0, 0, 0]).message
    assert "not connected" in check_theorem4_conditions(np.eye(3), [1, 1, 1]).message


def test_the_reports_example_tracks_and_v_never_rises():
    design = AdaptiveTracking.build(
        [2.0, 1.0, 5.0],
        S,
        [1, 0, 0],
        a0=-1.0,
        w=[2.0, 3.0],
        phi=lambda t: [np.cos(t), np.cos(2 * t)],
        gain=5.0,
    )
    run = design.simulate([1.0, -1.0, 0.5], 0.0, horizon=60.0, points=30001)
    assert run.success
    assert check_nonincreasing(run.t, run.lyapunov).holds
    # V' = a_0 X~^T (L+B) X~ <= 0 along the run, checked on the samples by finite differences
    dv = np.gradient(run.lyapunov, run.t)
    m = design.laplacian_plus_pinning
    err = run.tracking_error
    expected = design.a0 * np.einsum("ti,ij,tj->t", err, m, err)
    np.testing.assert_allclose(dv[5:-5], expected[5:-5], atol=2e-3 * np.abs(expected).max())
    assert np.abs(err[run.t >= 50]).max() < 0.05


def test_bad_designs():
    with pytest.raises(DimensionError):
        AdaptiveTracking.build([1.0], [[1]], [1.0], a0=1.0, w=[1.0], phi=lambda t: [1.0])
    with pytest.raises(DimensionError):
        AdaptiveTracking.build([1.0, 2.0], [[1]], [1.0], a0=-1.0, w=[1.0], phi=lambda t: [1.0])
