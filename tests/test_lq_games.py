"""The LQ game oracles on pinned networks, the graphical game and shared-state games,
against references written here from the papers' equations: the local-error dynamics of
Vamvoudakis, Lewis & Hudas (2012), coupled Riccati equations solved by simultaneous Lyapunov
iterations with scipy (not python-control, not Gauss-Seidel), and direct integration."""

import numpy as np
import pytest
import scipy.linalg as sla
from conftest import lyapunov_nash
from scipy.integrate import solve_ivp

from optcoord.errors import DimensionError
from optcoord.model.agents import AgentModel
from optcoord.optimal.games.lq_games import (
    LQGame,
    best_response,
    joint_policy_cost,
    nash_equilibrium,
)
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.oracles.lq_oracles import LQNetwork, consensus_start, linear_network

OSCILLATOR = np.array([[0.0, 1.0], [-1.0, 0.0]])  # the leader x_0' = A x_0: a harmonic orbit
S = np.array([[1, 0, 0], [1, 1, 0], [1, 1, 1]])  # 0 <- leader; 1 <- 0; 2 <- 0, 1
PIN = np.array([1.0, 0.0, 0.5])
B = [np.array([[0.0], [1.0]]), np.array([[0.0], [2.0]]), np.array([[0.5], [1.0]])]


def local_error_game(q_local, r_own, r_cross):
    """The graphical game in the paper's coordinates delta = ((L + G) kron I) e:
    delta_i' = A delta_i + (d_i + g_i) B_i u_i - sum_j e_ij B_j u_j (their (7))."""
    n, big_n = 2, 3
    links = S - np.eye(3)
    lg = np.diag(links.sum(1) + PIN) - links
    a = np.kron(np.eye(big_n), OSCILLATOR)
    bs = []
    for i in range(big_n):
        col = np.zeros((n * big_n, 1))
        for k in range(big_n):  # delta_k gets (d_k + g_k) B_k u_k, or -e_ki B_i u_i
            col[k * n : (k + 1) * n] = lg[k, i] * B[i]
        bs.append(col)
    ms = []
    for i in range(big_n):
        m = np.zeros((n * big_n, n * big_n))
        m[i * n : (i + 1) * n, i * n : (i + 1) * n] = q_local[i]
        ms.append(m)
    rs = [
        [r_own[i] if j == i else r_cross.get((i, j), np.zeros((1, 1))) for j in range(big_n)]
        for i in range(big_n)
    ]
    return np.kron(lg, np.eye(n)), a, bs, ms, rs


def graphical_network():
    q_local = [np.eye(2), np.diag([2.0, 0.5]), np.array([[1.0, 0.2], [0.2, 1.0]])]
    r_own = [np.array([[1.0]]), np.array([[0.5]]), np.array([[2.0]])]
    r_cross = {(1, 0): np.array([[0.3]]), (2, 0): np.array([[0.1]]), (2, 1): np.array([[0.2]])}
    net = LQNetwork.build(
        [OSCILLATOR] * 3,
        B,
        S,
        q=q_local,
        r=r_own,
        form="graphical_game",
        pinning=PIN,
        r_cross=r_cross,
        leader=[1.0, 0.0],
        leader_matrix=OSCILLATOR,
    )
    return net, local_error_game(q_local, r_own, r_cross)


def test_the_graphical_game_nash_equals_the_coupled_riccati_solution_in_local_errors():
    """Pinned network, heterogeneous B_i, a moving (oscillating) leader, neighbours' inputs
    weighed: the library's Nash in tracking errors e equals the reference's in delta."""
    net, (c, a, bs, ms, rs) = graphical_network()
    nash = nash_equilibrium(net, consensus_start(net))
    assert nash.success, nash.message
    k0 = [k @ np.linalg.inv(c) for k in consensus_start(net)]  # the same start, in delta
    ks_ref, ps_ref = lyapunov_nash(a, bs, ms, rs, k0)
    for i in range(3):
        np.testing.assert_allclose(nash.values[i], c.T @ ps_ref[i] @ c, rtol=1e-8, atol=1e-9)
        np.testing.assert_allclose(nash.gains[i], ks_ref[i] @ c, rtol=1e-8, atol=1e-9)


def test_joint_costs_on_the_tracking_error_equal_integration_of_the_real_system():
    """Agents and the oscillating leader simulated in their own coordinates, the graphical
    cost (with R_ij) integrated along: equal to z0^T P_i z0 with z = X - 1 kron x_0."""
    net, _ = graphical_network()
    ks = consensus_start(net)
    cost = joint_policy_cost(net, ks)
    assert cost.success
    links = S - np.eye(3)

    def rhs(_, y):
        x, x0 = y[:6].reshape(3, 2), y[6:8]
        e = (x - x0).ravel()
        u = [float((k @ e)[0]) * -1.0 for k in ks]
        dx = [OSCILLATOR @ x[i] + B[i][:, 0] * u[i] for i in range(3)]
        running = []
        for i in range(3):
            d = PIN[i] * (x[i] - x0) + sum(links[i, j] * (x[i] - x[j]) for j in range(3))
            r = net.r[i][0, 0] * u[i] ** 2
            r += sum(w[0, 0] * u[j] ** 2 for (l, j), w in net.r_cross.items() if l == i)
            running.append(d @ net.q_agent[i] @ d + r)
        return np.concatenate([np.ravel(dx), OSCILLATOR @ x0, running])

    x_start, leader = np.array([0.5, -0.2, 0.1, 0.3, -0.4, 0.2]), np.array([1.0, 0.0])
    sol = solve_ivp(
        rhs,
        (0, 80),
        np.concatenate([x_start, leader, np.zeros(3)]),
        rtol=1e-11,
        atol=1e-13,
        method="DOP853",
    )
    z0 = net.coordinates(x_start)
    np.testing.assert_allclose(sol.y[8:, -1], [cost.cost(i, z0) for i in range(3)], rtol=1e-7)


def test_report_cost_pinned_best_response_is_the_riccati_of_the_tracking_error():
    """Report form, one double integrator pinned (b = 2) to a leader parked at p = 3: the
    best response is care(A, B, b Q_0, R) on e = x - x_0."""
    a, b = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    q0 = np.diag([1.0, 0.1])
    net = LQNetwork.build([a], [b], [[1]], r=0.5, pinning=[2.0], q_leader=q0, leader=[3.0, 0.0])
    p = sla.solve_continuous_are(a, b, 2.0 * q0, np.array([[0.5]]))
    result = best_response(net, 0, [np.zeros((1, 2))])
    np.testing.assert_allclose(result.p, p, rtol=1e-10)
    np.testing.assert_allclose(net.coordinates([3.5, 1.0]), [0.5, 1.0])


def test_a_leader_that_drives_the_tracking_error_is_refused():
    with pytest.raises(DimensionError, match=r"agent 1: \(A_i - A_0\) x_0\(t\) != 0"):
        LQNetwork.build(
            [OSCILLATOR, np.zeros((2, 2))],
            B[:2],
            [[1, 0], [1, 1]],
            pinning=[1.0, 0.0],
            leader=[1.0, 0.0],
            leader_matrix=OSCILLATOR,
        )


def test_a_shared_state_two_player_game_against_the_coupled_riccati_equations():
    """Vamvoudakis & Lewis (2011)'s setting, linear: x' = A x + B_1 u_1 + B_2 u_2, each player
    with its Q_k and R_kj."""
    rng = np.random.default_rng(3)
    a = np.array([[-1.0, 1.0, 0.0], [0.0, -0.5, 1.0], [0.3, 0.0, 0.2]])
    bs = [rng.normal(size=(3, 1)), rng.normal(size=(3, 2))]
    ms = [np.eye(3), np.diag([0.5, 2.0, 1.0])]
    rs = [[np.eye(1), 0.5 * np.eye(2)], [0.25 * np.eye(1), np.diag([1.0, 2.0])]]
    game = LQGame.build(a, bs, ms, rs)
    p0 = sla.solve_continuous_are(a, np.hstack(bs), 10 * np.eye(3), np.eye(3))
    k0 = [bs[0].T @ p0, bs[1].T @ p0]
    nash = nash_equilibrium(game, k0)
    assert nash.success, nash.message
    ks_ref, ps_ref = lyapunov_nash(a, bs, ms, rs, k0)
    for i in range(2):
        np.testing.assert_allclose(nash.values[i], ps_ref[i], rtol=1e-9, atol=1e-11)
        np.testing.assert_allclose(nash.gains[i], ks_ref[i], rtol=1e-9, atol=1e-11)
        a_i = a - bs[1 - i] @ ks_ref[1 - i]
        p = nash.values[i]
        w = ms[i] + ks_ref[1 - i].T @ rs[i][1 - i] @ ks_ref[1 - i]
        residual = a_i.T @ p + p @ a_i + w - p @ bs[i] @ np.linalg.solve(rs[i][i], bs[i].T) @ p
        assert np.abs(residual).max() < 1e-9


def test_linear_network_carries_the_graphical_form_and_the_cross_weights():
    double = AgentModel.linear([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]])
    ocp = NetworkOCP.build(
        [double] * 3,
        S,
        q=[1.0, 2.0, 3.0],
        r=[1.0, 2.0, 4.0],
        form="graphical_game",
        pinning=PIN,
        r_cross={(1, 0): 0.5},
    )
    net = linear_network(ocp)
    assert net is not None and net.form == "graphical_game"
    assert [float(q[0, 0]) for q in net.q_agent] == [1.0, 2.0, 3.0]
    assert set(net.r_cross) == {(1, 0)} and net.r_cross[(1, 0)][0, 0] == 0.5
    # agent 1's neighbourhood error is x_1 - x_0 (d_1 = 1, b_1 = 0): M_1 = 2 (e_1 - e_0)^2-ish
    m1 = net.state_weight(1)
    e = np.array([0.3, 0.0, -0.2, 0.0, 0.7, 0.0])
    assert e @ m1 @ e == pytest.approx(2.0 * (-0.2 - 0.3) ** 2, rel=1e-14)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"q": [[1.0, 0.5], [0.0, 1.0]]}, r"q\[0,1\]: expected a symmetric matrix"),
        ({"q": [[1.0, 2.0], [2.0, 1.0]]}, r"q\[0,1\]: expected positive semidefinite"),
        ({"r": [1.0, 0.0]}, r"r\[1\]: expected positive definite"),
        ({"r": -1.0}, r"r\[0\]: expected positive definite"),
        ({"r_cross": -0.1}, r"r_cross\[0,1\]: expected positive semidefinite"),
        ({"q_leader": [[1.0, 0.0], [0.0, -1.0]], "pinning": [1.0, 0.0]}, "q_leader: expected"),
        ({"form": "graphical_game", "q": [1.0, [[1, 0], [0, -2]]]}, r"q\[1\]: expected pos"),
        ({"form": "nash"}, "form: expected one of report, graphical_game"),
        ({"pinning": [1.0, -1.0]}, "pinning: expected 2 numbers >= 0"),
    ],
)
def test_the_python_builder_validates_each_weight_by_name(kwargs, message):
    double = AgentModel.linear([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]])
    with pytest.raises(DimensionError, match=message):
        NetworkOCP.build([double] * 2, [[1, 1], [1, 1]], **kwargs)


def test_the_graphical_game_example_learns_the_nash_equilibrium_through_the_cli(tmp_path):
    """optcoord/examples/graphical_game_pinned.toml through `pi` and `optimality`: the learned
    values equal the coupled-Riccati Nash of the paper's local-error equations (scipy
    reference above) at the file's initial state, and the epsilon-Nash gap vanishes."""
    import json

    from optcoord.cli import main
    from optcoord.io.examples import example_path

    path = example_path("graphical_game_pinned.toml")
    assert main(["optimality", str(path), "--out", str(tmp_path / "o")]) == 0
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    last = report["iterations"][-1]["agents"]
    # the reference: scalar agents x' = 0.5 x + b_i u on the complete graph, b_0 = 1, b_2 = 0.5
    b, pin = np.array([1.0, 2.0, 0.5]), np.array([1.0, 0.0, 0.5])
    q, r = [1.0, 2.0, 0.5], [1.0, 0.5, 2.0]
    lg = np.diag(2.0 + pin) - (np.ones((3, 3)) - np.eye(3))
    bs = [(lg[:, i] * b[i])[:, None] for i in range(3)]  # delta' = 0.5 delta + sum (L+G)e_i b_i u_i
    ms = [np.diag([q[i] if k == i else 0.0 for k in range(3)]) for i in range(3)]
    cross = {
        (i, j): (0.3 if (i, j) == (1, 0) else 0.1) for i in range(3) for j in range(3) if i != j
    }
    rs = [[np.array([[r[i] if i == j else cross[(i, j)]]]) for j in range(3)] for i in range(3)]
    k0 = [4.0 * np.eye(3)[[i]] for i in range(3)]  # u_i = -4 delta_i
    _, ps = lyapunov_nash(0.5 * np.eye(3), bs, ms, rs, k0)
    delta0 = lg @ np.array([0.4, -0.3, 0.2])
    for i, row in enumerate(last):
        assert row["claimed"] == pytest.approx(delta0 @ ps[i] @ delta0, rel=1e-7)
        assert row["nash_value"] == pytest.approx(delta0 @ ps[i] @ delta0, rel=1e-8)
    assert report["nash_gap"]["holds"], report["nash_gap"]


@pytest.mark.parametrize(
    ("cost", "key", "expected"),
    [
        ('form = "nash"', "cost.form", "expected one of 'report', 'graphical_game'"),
        ('form = "graphical_game"\nQ = {default = 1.0}', "cost.Q", "weighs agents, not links"),
        ('form = "graphical_game"\nQ = [1.0, -1.0]', "cost.Q[1]", "positive semidefinite"),
        ("R_neighbours = -0.5", "cost.R_neighbours", "positive semidefinite"),
        ('R_neighbours = {"0,2" = 1.0}', "cost.R_neighbours.0,2", "never receives"),
        ('R_neighbours = {"1,0" = 1.0}', "cost.R_neighbours", 'no weight for link "0,1"'),
        ("R = [1.0, 2.0, 3.0]", "cost.R", "expected one weight per agent (2), got 3"),
    ],
)
def test_bad_cost_keys_exit_2_naming_the_key(tmp_path, capsys, cost, key, expected):
    from optcoord.cli import main

    text = (
        '[network]\nmatrices = [[[1, 1], [1, 1]]]\n[[agents]]\npreset = "single_integrator"\n'
        f"count = 2\ninitial = [[0.1], [0.2]]\n[cost]\n{cost}\n"
    )
    path = tmp_path / "p.toml"
    path.write_text(text)
    assert main(["pi", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err and expected in err, err


def test_a_graphical_cost_bug_planted_in_optcoord_is_caught_by_verify(monkeypatch, tmp_path):
    """The learner's neighbourhood error loses the leader term b_i0 (x_i - x_0): its world is
    self-consistent, but verify prices the policy with the file's graphical-game cost."""
    import json

    from optcoord.cli import main
    from optcoord.io.examples import example_path

    def no_leader(self, i, xi, x):
        return sum((xi - self.agent_state(x, j) for j in self.neighbours(i)), 0 * xi)

    monkeypatch.setattr(NetworkOCP, "_neighbourhood_error", no_leader)
    path = example_path("graphical_game_pinned.toml")
    main(["optimality", str(path), "--out", str(tmp_path / "o")])
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert not report["nash_gap"]["holds"]
    last = report["iterations"][-1]["agents"]
    assert max(abs(r["actual"] - r["claimed"]) / r["actual"] for r in last) > 0.05
