import control
import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp

from optcoord.optimal.oracles.lq_oracles import (
    LQNetwork,
    best_response,
    joint_policy_cost,
    kleinman,
    nash_equilibrium,
)

RING = np.array([[1, 1, 0], [0, 1, 1], [1, 0, 1]])  # report Sec. 5.1.3


def ring_network(q=1.0, r=0.25):
    return LQNetwork.build([[[0.0]]] * 3, [[[1.0]]] * 3, RING, q=q, r=r)


def difference_gains(k):
    """u_i = -k (x_i - x_{i+1}) on the ring: K_i as rows of the stacked state."""
    rows = []
    for i in range(3):
        row = np.zeros((1, 3))
        row[0, i], row[0, (i + 1) % 3] = k, -k
        rows.append(row)
    return rows


def integrated_costs(a_cl, weights, x0, horizon=60.0):
    """Slow reference: integrate x' = A_cl x with the running costs x^T W_i x appended."""
    n = a_cl.shape[0]

    def rhs(_, z):
        x = z[:n]
        return np.concatenate([a_cl @ x, [x @ w @ x for w in weights]])

    sol = solve_ivp(
        rhs,
        (0, horizon),
        np.concatenate([x0, np.zeros(len(weights))]),
        rtol=1e-11,
        atol=1e-13,
        method="DOP853",
    )
    return sol.y[n:, -1]


def test_joint_policy_cost_matches_integration_on_the_ring():
    net = ring_network()
    gains = difference_gains(1.5)
    result = joint_policy_cost(net, gains)
    assert result.success and result.spectral_abscissa < 0
    a_cl = -np.vstack(gains)
    weights = []
    for i in range(3):
        j = (i + 1) % 3
        w = np.zeros((3, 3))
        w[i, i] = w[j, j] = 1.0
        w[i, j] = w[j, i] = -1.0
        weights.append(w + 0.25 * gains[i].T @ gains[i])
    x0 = np.array([0.5, 0.2, 0.3])
    expected = integrated_costs(a_cl, weights, x0)
    got = [result.cost(i, x0) for i in range(3)]
    np.testing.assert_allclose(got, expected, rtol=1e-8)


def test_joint_policy_cost_reports_divergence_and_rejects_non_consensus_policies():
    net = ring_network()
    unstable = joint_policy_cost(net, difference_gains(-1.0))
    assert unstable.status == "unstable" and not unstable.success
    from optcoord.errors import DimensionError

    with pytest.raises(DimensionError, match="consensus subspace"):
        joint_policy_cost(net, [np.array([[1.0, 0, 0]])] * 3)


def test_heterogeneous_stable_agents_use_full_coordinates():
    net = LQNetwork.build([[[-1.0]], [[-2.0]]], [[[1.0]], [[1.0]]], [[1, 1], [1, 1]], q=1.0, r=1.0)
    assert net.disagreement_basis() is None
    gains = [np.array([[0.5, -0.2]]), np.array([[0.0, 0.3]])]
    res = joint_policy_cost(net, gains)
    a_cl = np.diag([-1.0, -2.0]) - np.vstack(gains)
    w0 = np.array([[1.0, -1.0], [-1.0, 1.0]])
    expected = integrated_costs(
        a_cl,
        [w0 + gains[0].T @ gains[0], w0 + gains[1].T @ gains[1]],
        np.array([1.0, -0.5]),
        horizon=40.0,
    )
    np.testing.assert_allclose(
        [res.cost(0, [1.0, -0.5]), res.cost(1, [1.0, -0.5])], expected, rtol=1e-8
    )


def reduced(net, others_gains, i):
    """Independent construction of agent i's reduced Riccati data (orthonormal complement)."""
    w = sla.orth(np.eye(3) - np.ones((3, 3)) / 3)  # 3 x 2, columns orthogonal to 1
    a = -sum(np.eye(3)[:, [j]] @ others_gains[j] for j in range(3) if j != i)
    m = np.zeros((3, 3))
    for (l, j), q in net.q.items():
        if l == i:
            d = np.zeros(3)
            d[l], d[j] = 1, -1
            m += q[0, 0] * np.outer(d, d)
    return w, w.T @ a @ w, w.T @ np.eye(3)[:, [i]], w.T @ m @ w


def test_best_response_solves_the_reduced_riccati_equation():
    net = ring_network()
    gains = difference_gains(1.0)
    res = best_response(net, 0, gains)
    assert res.success
    w, a, b, q = reduced(net, gains, 0)
    p_ref = sla.solve_continuous_are(a, b, q, np.array([[0.25]]))  # scipy, not python-control
    np.testing.assert_allclose(w.T @ res.p @ w, p_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res.k @ np.ones(3), 0.0, atol=1e-12)  # uses differences only
    # optimal: no other consensus policy of agent 0 does better from a random state
    x0 = np.array([0.5, 0.2, 0.3])
    best = joint_policy_cost(net, [res.k, *gains[1:]]).cost(0, x0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        d = rng.normal(size=(1, 3))
        d -= d.mean()
        other = joint_policy_cost(net, [res.k + 0.1 * d, *gains[1:]])
        if other.success:
            assert other.cost(0, x0) >= best - 1e-12


def test_nash_equilibrium_satisfies_the_coupled_riccati_equations():
    net = ring_network()
    nash = nash_equilibrium(net, difference_gains(1.0))
    assert nash.success, nash.message
    for i in range(3):
        w, a, b, q = reduced(net, list(nash.gains), i)
        p = w.T @ nash.values[i] @ w
        residual = a.T @ p + p @ a - p @ b @ b.T @ p / 0.25 + q
        assert np.abs(residual).max() < 1e-9
        np.testing.assert_allclose(nash.gains[i], (b.T @ p / 0.25) @ w.T, atol=1e-9)


@pytest.mark.parametrize("seed", range(8))
def test_kleinman_equals_care(seed):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(1, 11)), int(rng.integers(1, 4))
    a = rng.normal(size=(n, n))
    b = rng.normal(size=(n, m))
    q = np.eye(n) + 0.1 * np.diag(rng.random(n))
    r = np.eye(m) * rng.uniform(0.5, 2.0)
    # a stabilising start from a different (heavier-state) LQR, solved by scipy
    p0 = sla.solve_continuous_are(a, b, 100 * np.eye(n), np.eye(m))
    k0 = b.T @ p0
    result = kleinman(a, b, q, r, k0)
    reference, _, _ = control.care(a, b, q, r)
    assert result.success and result.iterations <= 15
    np.testing.assert_allclose(result.p, reference, rtol=1e-9, atol=1e-10 * np.abs(reference).max())


def test_kleinman_from_a_destabilising_start_is_a_status():
    result = kleinman([[1.0]], [[1.0]], [[1.0]], [[1.0]], [[0.5]])  # 1 - 0.5 > 0
    assert result.status == "unstable" and not result.success


def test_a_lone_agent_without_a_leader_has_nothing_to_respond_to():
    # one agent, no leader: no disagreement coordinates; it used to crash inside care
    net = LQNetwork.build([[[1.0]]], [[[1.0]]], [[1]], q=1.0, r=1.0)
    result = best_response(net, 0, [np.zeros((1, 1))])
    assert result.status == "converged" and result.success
    assert np.all(result.p == 0) and "no disagreement" in result.message


def test_linear_network_reads_a_b_links_and_weights_from_the_problem():
    """linear_network, against the matrices written out: two double integrators and a
    damped agent on a directed line, heterogeneous weights; None whenever it cannot apply."""
    from optcoord.model.agents import AgentModel
    from optcoord.optimal.network_ocp import NetworkOCP
    from optcoord.optimal.oracles.lq_oracles import linear_network

    double = AgentModel.linear([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]])
    damped = AgentModel.from_strings(["p", "v"], ["u"], ["v", "-0.5*v + 0.25*p"], [["0"], ["2"]])
    s = [[1, 0, 0], [1, 1, 0], [0, 1, 1]]
    ocp = NetworkOCP.build([double, double, damped], s, q=np.diag([2.0, 1.0]), r=0.5)
    net = linear_network(ocp)
    assert net is not None
    np.testing.assert_array_equal(net.a[2], [[0.0, 1.0], [0.25, -0.5]])
    np.testing.assert_array_equal(net.b[2], [[0.0], [2.0]])
    np.testing.assert_array_equal(net.a[0], [[0.0, 1.0], [0.0, 0.0]])
    assert sorted(net.q) == [(1, 0), (2, 1)]
    np.testing.assert_array_equal(net.q[(2, 1)], np.diag([2.0, 1.0]))
    assert all(np.array_equal(r, [[0.5]]) for r in net.r)
    assert net.a[0].dtype == np.float64 and net.b[0].dtype == np.float64
    affine = AgentModel.from_strings(["p", "v"], ["u"], ["v + 1", "-v"], [["0"], ["1"]])
    assert linear_network(NetworkOCP.build([affine] * 2, [[1, 1], [1, 1]])) is None
    state_gain = AgentModel.from_strings(["p", "v"], ["u"], ["v", "-v"], [["0"], ["1 + p"]])
    assert linear_network(NetworkOCP.build([state_gain] * 2, [[1, 1], [1, 1]])) is None
    cubic = AgentModel.from_strings(["p", "v"], ["u"], ["v", "-v**3"], [["0"], ["1"]])
    assert linear_network(NetworkOCP.build([cubic] * 2, [[1, 1], [1, 1]])) is None
    led = NetworkOCP.build([double] * 2, [[1, 1], [1, 1]], pinning=[1.0, 0.0])
    pinned = linear_network(led)
    assert pinned is not None and pinned.pinned and pinned.disagreement_basis() is None
    np.testing.assert_array_equal(pinned.pinning, [1.0, 0.0])
    # a static leader away from the origin where A x_0 != 0: no finite LQ value, no reference
    away = NetworkOCP.build([double] * 2, [[1, 1], [1, 1]], pinning=[1.0, 0.0], leader=[0.0, 1.0])
    assert linear_network(away) is None
    # ... but a leader at a position (velocity 0) is an equilibrium of double integrators
    still = NetworkOCP.build([double] * 2, [[1, 1], [1, 1]], pinning=[1.0, 0.0], leader=[2.0, 0.0])
    assert linear_network(still) is not None


def test_kleinman_statuses_messages_and_iterations():
    """Converged: the iteration count and P against care; max_iterations when the tolerance
    cannot be met in the iterations allowed; unstable names the iteration."""
    a, b, q, r = [[1.0]], [[1.0]], [[1.0]], [[1.0]]
    p_star = 1.0 + np.sqrt(2.0)  # 2 p - p^2 + 1 = 0
    done = kleinman(a, b, q, r, [[3.0]])
    assert (
        done.status == "converged" and done.message == f"converged in {done.iterations} iterations"
    )
    assert done.p[0, 0] == pytest.approx(p_star, rel=1e-12) and done.k[0, 0] == pytest.approx(
        p_star
    )
    short = kleinman(a, b, q, r, [[3.0]], max_iterations=2)
    assert (short.status, short.success, short.iterations) == ("max_iterations", False, 2)
    assert short.message == "no convergence in 2 iterations"
    assert np.isfinite(short.p).all() and short.k.shape == (1, 1)
    bad = kleinman(a, b, q, r, [[0.5]])
    assert bad.message == "iteration 0: A - B K is not Hurwitz (spectral abscissa 0.5)"
    assert bad.iterations == 0 and np.isnan(bad.p).all()


def test_build_defaults_and_refusals():
    net = LQNetwork.build([[[0.0]]] * 3, [[[1.0]]] * 3, RING)
    assert sorted(net.q) == [(0, 1), (1, 2), (2, 0)]
    assert all(np.array_equal(q, [[1.0]]) for q in net.q.values())  # q = 1 by default
    assert all(np.array_equal(r, [[1.0]]) for r in net.r) and net.a[0].dtype == np.float64
    two = LQNetwork.build([np.zeros((2, 2))] * 2, [np.ones((2, 1))] * 2, [[1, 1], [0, 1]], r=[2, 3])
    assert [float(r[0, 0]) for r in two.r] == [2.0, 3.0] and two.n_states == 2
    from optcoord.errors import DimensionError

    line = [[1, 0], [0, 1]]
    bad = [
        ("a/b: expected N matrices A_i", [np.zeros((2, 2))], [np.ones((2, 1))] * 2, [[1]]),
        ("a/b: expected N matrices", [np.zeros((2, 2))] * 2, [np.ones((3, 1))] * 2, line),
        ("links: expected a 2 x 2 matrix", [np.zeros((1, 1))] * 2, [np.ones((1, 1))] * 2, [[1]]),
    ]
    for message, a, b, links in bad:
        with pytest.raises(DimensionError, match=message):
            LQNetwork.build(a, b, links)
    with pytest.raises(DimensionError, match="q: expected one weight per link"):
        LQNetwork.build([[[0.0]]] * 3, [[[1.0]]] * 3, RING, q={(0, 1): 1.0})
    with pytest.raises(DimensionError, match=r"r: expected 3 weights \(one per agent\), got 2"):
        LQNetwork.build([[[0.0]]] * 3, [[[1.0]]] * 3, RING, r=[1.0, 1.0])


def test_failure_paths_carry_their_numbers():
    net = ring_network()
    unstable = joint_policy_cost(net, difference_gains(-1.0))  # u_i = +(x_i - x_j): unstable
    assert unstable.status == "unstable" and not unstable.success
    assert unstable.message.startswith("closed loop not Hurwitz in disagreement coordinates")
    assert all(np.isnan(p).all() and p.shape == (3, 3) for p in unstable.p)
    good = joint_policy_cost(net, difference_gains(1.0))
    assert good.message == "costs from Lyapunov equations" and good.status == "converged"
    from optcoord.errors import DimensionError

    with pytest.raises(DimensionError, match=r"gains: expected 3 matrices K_i of shape \(m_i, 3\)"):
        joint_policy_cost(net, difference_gains(1.0)[:2])
    with pytest.raises(DimensionError, match="acts on the consensus subspace"):
        joint_policy_cost(net, [np.array([[1.0, 0.0, 0.0]])] * 3)
    short = nash_equilibrium(net, difference_gains(1.0), max_iterations=1)
    assert (short.status, short.success, short.iterations) == ("max_iterations", False, 1)
    assert short.message == f"no convergence in 1 sweeps (last change {short.history[-1]:.3g})"
    assert len(short.history) == 1 and short.values == () and len(short.gains) == 3
    done = nash_equilibrium(net, difference_gains(1.0))
    assert done.success and done.message == f"converged in {done.iterations} sweeps"
    assert len(done.history) == done.iterations and done.history[-1] <= 1e-12
    assert len(done.values) == 3 and done.history[0] > 1e-12
    response = best_response(net, 0, difference_gains(1.0))
    assert response.message == "agent 0: best response by care" and response.k.shape == (1, 3)
