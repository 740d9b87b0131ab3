import numpy as np
import pytest

from optcoord.apps.coverage import off_centre
from optcoord.apps.formation import MovingFrame, sign_formation, unicycle_inputs
from optcoord.model.network import SwitchingSequence
from verify.observers import check_observer_gains

RING4 = [[1, 1, 0, 0], [0, 1, 1, 0], [0, 0, 1, 1], [1, 0, 0, 1]]


def circle_frame():
    return MovingFrame(
        q0=lambda t: [np.sin(0.2 * t), -np.cos(0.2 * t)],
        q0_dot=lambda t: [0.2 * np.cos(0.2 * t), 0.2 * np.sin(0.2 * t)],
    )


def test_moving_frame_is_orthonormal_and_follows_the_tangent():
    frame = circle_frame()
    for t in (0.0, 1.3, 7.9):
        e1, e2 = frame.axes(t)
        assert e1 @ e2 == pytest.approx(0.0, abs=1e-15)
        assert np.linalg.norm(e1) == pytest.approx(1.0)
        assert e1[0] * e2[1] - e1[1] * e2[0] == pytest.approx(1.0)  # right-handed
        np.testing.assert_allclose(e1, [np.cos(0.2 * t), np.sin(0.2 * t)], atol=1e-15)


def test_inverse_linearisation_recovers_the_off_centre_velocity():
    rng = np.random.default_rng(0)
    theta, u, r = rng.uniform(-3, 3, 5), rng.normal(size=(5, 2)), 0.15
    vw = unicycle_inputs(theta, u, r)
    # z' = [[cos, -R sin], [sin, R cos]] [v, w] (report (76) with b = R)
    back = np.column_stack(
        [
            np.cos(theta) * vw[:, 0] - r * np.sin(theta) * vw[:, 1],
            np.sin(theta) * vw[:, 0] + r * np.cos(theta) * vw[:, 1],
        ]
    )
    np.testing.assert_allclose(back, u, atol=1e-14)


def test_sign_formation_reaches_the_shape_on_a_moving_circle():
    seq = SwitchingSequence([RING4], 0.1, periodic=True)
    alpha = np.array([[0.5, 0.0], [0.0, 0.5], [-0.5, 0.0], [0.0, -0.5]])
    z0 = np.array([[0.4, -0.2], [-0.6, -1.4], [0.2, 0.3], [1.0, -1.6]])
    run = sign_formation(
        seq, circle_frame(), [(0.0, alpha)], z0, np.zeros(4), horizon=8.0, samples=400
    )
    assert run.success and run.formation_error[-1] < 1e-9
    # the error coordinates obey sign consensus: the extremes never move outwards
    hi, lo = run.w.max(axis=1), run.w.min(axis=1)
    assert np.all(np.diff(hi, axis=0) <= 1e-12) and np.all(np.diff(lo, axis=0) >= -1e-12)
    # z is desired + w, and the reconstructed headings make the off-centre point move with z
    np.testing.assert_allclose(run.z, run.desired + run.w, atol=1e-14)
    centres = run.z[-1] - 0.1 * np.column_stack([np.cos(run.theta[-1]), np.sin(run.theta[-1])])
    poses = np.column_stack([centres, run.theta[-1]])
    np.testing.assert_allclose(off_centre(poses, 0.1), run.z[-1], atol=1e-12)


def test_observer_gains_meet_12_13_where_links_exist():
    from optcoord.apps.formation import observer_gains

    links = np.array([[False, False, False], [True, False, False], [True, True, False]])
    lead = np.array([True, False, False])
    for mode in ("tree", "equal"):
        a, a0 = observer_gains(links, lead, 0.2, mode=mode)
        verdict = check_observer_gains(a, a0, lead, 0.2)
        assert verdict.holds, verdict.message
        assert a.sum(axis=1)[1] == pytest.approx(0.3)
    tree, _ = observer_gains(links, lead, 0.2)
    assert tree[2, 0] == pytest.approx(0.3) and tree[2, 1] == 0.0  # follows its parent only
    lonely = np.zeros((3, 3), bool)
    verdict = check_observer_gains(*observer_gains(lonely, lead, 0.2), lead, 0.2)
    assert not verdict.holds and verdict.counterexample["agent"] == 1
    assert verdict.counterexample["total"] == 0.0 and verdict.margin == pytest.approx(-0.2)


# three robots on a complete network, robot 0 sees the leader moving along x at 0.1 m/s; in a
# line behind it (offsets), from poses off the line
CHAINED_LINE = (
    SwitchingSequence([[[1, 1, 1], [1, 1, 1], [1, 1, 1]]], 0.1, periodic=True),
    lambda t: [0.1 * t, 0.0, 0.0],
    0.1,
    [True, False, False],
    [[0, 0], [-1, 0], [-2, 0]],
    [[0, 0, 0], [-1, 0.5, 0], [-2, -0.5, 0]],
)


def test_observers_converge_in_finite_time_to_a_sampling_neighbourhood():
    from optcoord.apps.formation import chained_formation

    run = chained_formation(*CHAINED_LINE, horizon=30.0)
    assert run.success
    late = run.t >= 20
    # finite-time convergence to a neighbourhood set by the sampling: a few steps of size
    # T_s x (largest total gain)
    assert run.observer_error[late].max() < 0.2


def test_off_centre_and_chained_transformations_round_trip_and_report_singularities():
    from optcoord.apps.formation import (
        chained_inputs,
        from_chained,
        to_chained,
        unicycle_from_chained_inputs,
    )
    from optcoord.errors import DimensionError

    rng = np.random.default_rng(4)
    poses = np.column_stack([rng.normal(size=(20, 2)), rng.uniform(-1.4, 1.4, 20)])
    np.testing.assert_allclose(from_chained(to_chained(poses)), poses, atol=1e-13)
    v, w = rng.normal(size=20), rng.normal(size=20)
    back = unicycle_from_chained_inputs(poses[:, 2], chained_inputs(poses[:, 2], v, w))
    np.testing.assert_allclose(back, np.column_stack([v, w]), atol=1e-12)
    # the off-centre point (56) and its inverse
    r = 0.2
    p = off_centre(poses, r)
    centre = p - r * np.column_stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])])
    np.testing.assert_allclose(centre, poses[:, :2], atol=1e-14)
    u = rng.normal(size=(20, 2))
    vw = unicycle_inputs(poses[:, 2], u, r)
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    np.testing.assert_allclose(
        np.column_stack([c * vw[:, 0] - r * s * vw[:, 1], s * vw[:, 0] + r * c * vw[:, 1]]),
        u,
        atol=1e-13,
    )
    with pytest.raises(DimensionError, match="robot 1"):
        to_chained([[0, 0, 0.3], [1, 1, np.pi / 2]])
    with pytest.raises(DimensionError, match="singularity"):
        chained_inputs([np.pi / 2], [1.0], [0.0])


def test_observers_fail_to_track_when_12_13_are_violated():
    from optcoord.apps.formation import chained_formation

    good = chained_formation(*CHAINED_LINE, horizon=30.0)
    bad = chained_formation(*CHAINED_LINE, horizon=30.0, observer_margin=-0.5)  # total 0.5 d < d
    v_good = check_observer_gains(
        good.observer_gains, good.leader_gains, good.sees_leader, good.leader_rates
    )
    v_bad = check_observer_gains(bad.observer_gains, bad.leader_gains, bad.sees_leader, 0.1)
    assert v_good.holds and v_good.margin == pytest.approx(0.5 * 0.1)  # tree gains: 1.5 d
    assert not v_bad.holds and v_bad.counterexample["instants_violating"] == len(bad.t) - 1
    assert v_bad.margin == pytest.approx(-0.5 * 0.1)
    assert good.observer_error[-1] < 0.2
    assert bad.observer_error[-1] > 10 * good.observer_error[-1]
    assert np.all(np.diff(bad.observer_error[-100:]) >= -1e-12)  # falling further behind


def test_observer_check_rejects_a_crafted_violation_and_names_it():
    # robot 2 at instant 1 gets 0.19 < d = 0.2; diagonal entries are not links
    alpha = np.zeros((3, 3, 3))
    alpha[:, 1, 0] = alpha[:, 2, 1] = 0.25
    alpha[:, 2, 2] = 5.0
    alpha[1, 2, 1] = 0.19
    v = check_observer_gains(alpha, [0.3, 0, 0], [True, False, False], 0.2)
    assert not v.holds
    assert (v.counterexample["instant"], v.counterexample["agent"]) == (1, 2)
    assert v.counterexample["total"] == pytest.approx(0.19)
    assert v.margin == pytest.approx(-0.01) and v.counterexample["instants_violating"] == 1
    # equality is a violation: (12)-(13) are strict
    assert not check_observer_gains(alpha[:1], [0.2, 0, 0], [True, False, False], 0.2).holds
