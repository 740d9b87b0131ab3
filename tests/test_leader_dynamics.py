"""Leaders with dynamics x_0' = f_0(x_0): problem files, policy iteration,
collocation best responses, the optimality references and learning from records, against a
coupled-Riccati Nash equilibrium of the tracking errors written here (scipy Lyapunov
iterations) - nothing of optcoord's LQ oracles."""

import json

import numpy as np
import pytest
from conftest import cli_learn, cli_record, lyapunov_nash

from optcoord.cli import main
from optcoord.io.examples import example_path
from optcoord.io.problem_file import load_problem, problem_from_dict
from optcoord.jobs.optimality import compare_iterates
from optcoord.jobs.pi import run_pi
from optcoord.model.agents import AgentModel
from optcoord.model.leader import LeaderModel
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.oracles.lq_oracles import linear_network
from optcoord.optimal.residuals import Residuals

EXAMPLE = example_path("oscillating_leader.toml")
A = np.array([[0.0, 1.0], [-1.0, 0.0]])
B = [np.array([[0.0], [g]]) for g in (1.0, 2.0, 1.5)]
PIN, Q, R = np.array([1.0, 0.0, 0.5]), np.diag([4.0, 2.0]), [0.25, 0.5, 0.25]


def tracking_error_nash():
    """The example's game on e = x - 1 kron x_0: e' = (I kron A) e + sum_i E_i B_i u_i (the
    leader has the agents' A), cost (22) with every agent hearing the others."""
    a = np.kron(np.eye(3), A)
    bs, ms = [], []
    for i in range(3):
        b = np.zeros((6, 1))
        b[2 * i : 2 * i + 2] = B[i]
        bs.append(b)
        m = np.zeros((6, 6))
        for j in range(3):
            if j != i:
                d = np.zeros((1, 3))
                d[0, i], d[0, j] = 1.0, -1.0
                m += np.kron(d.T @ d, Q)
        m[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] += PIN[i] * Q
        ms.append(m)
    rs = [[np.array([[R[i] if i == j else 0.0]]) for j in range(3)] for i in range(3)]
    k0 = []
    for i in range(3):  # u_i = -0.5 B_i^T (sum_j (e_i - e_j) + b_i e_i): the default policy
        k = np.zeros((1, 6))
        k[:, 2 * i : 2 * i + 2] = 0.5 * (2 + PIN[i]) * B[i].T
        for j in range(3):
            if j != i:
                k[:, 2 * j : 2 * j + 2] = -0.5 * B[i].T
        k0.append(k)
    return lyapunov_nash(a, bs, ms, rs, k0)


def test_the_example_file_reads_the_leader_dynamics():
    problem = load_problem(EXAMPLE)
    leader = problem.leader_model
    assert leader is not None and leader.state == ("p", "v")
    np.testing.assert_array_equal(leader.initial, [1.0, 0.0])
    np.testing.assert_array_equal(leader.linear_matrix(), A)
    ocp = NetworkOCP.from_problem(problem)
    assert ocp.moving and ocp.state_size == 8
    np.testing.assert_array_equal(ocp.network_state(problem.initial)[6:], [1.0, 0.0])


def test_policy_iteration_and_collocation_track_the_oscillating_leader():
    """Model-based PI from the default consensus feedback: values equal the tracking-error
    Nash of the reference within 1e-7; the collocation best responses, the LQ references and
    verify's own integration of the file's cost agree, and the epsilon-Nash gap vanishes."""
    problem = load_problem(EXAMPLE)
    result, origin = run_pi(problem)
    assert result.success, result.message
    assert "tracking-error coordinates" in origin
    ocp = NetworkOCP.from_problem(problem)
    x0 = ocp.network_state(problem.initial)
    e0 = x0[:6] - np.tile(x0[6:], 3)
    _, ps = tracking_error_nash()
    res = Residuals(ocp, result.bases)
    for i in range(3):
        value = float(res.value(i)(x0, result.theta[i]))
        assert value == pytest.approx(e0 @ ps[i] @ e0, rel=1e-7)
    comparison = compare_iterates(ocp, result.bases, [result.theta], [x0], lq=linear_network(ocp))
    for i, row in enumerate(comparison.iteration(0)):
        reference = e0 @ ps[i] @ e0
        assert row.actual == pytest.approx(reference, rel=1e-7)
        assert row.best_response == pytest.approx(reference, rel=1e-6)
        assert row.nash_value == pytest.approx(reference, rel=1e-8)
    assert comparison.nash_gap.holds, comparison.nash_gap.reason


def test_a_record_with_the_moving_leader_learns_the_same_values_off_policy(tmp_path):
    """`optcoord record` writes the leader's x_0(t); off-policy learning reads it (no f, no g
    used) and finds the reference's weights."""
    rec, out = tmp_path / "rec.npz", tmp_path / "pi"
    assert cli_record(EXAMPLE, rec, "--noise", "0.5", "--horizon", "20", "--dt", "0.005") == 0
    data = np.load(rec)
    leader = data["x0"]
    np.testing.assert_allclose(leader[:, 0], np.cos(data["t"]), atol=1e-8)  # p_0 = cos t
    assert cli_learn(EXAMPLE, rec, out, "--quadrature", "simpson") == 0
    learned = json.loads((out / "pi.json").read_text())
    assert learned["status"] == "converged"
    problem = load_problem(EXAMPLE)
    model, _ = run_pi(problem)
    for agent, theta in zip(learned["agents"], model.theta, strict=True):
        np.testing.assert_allclose(agent["theta"], theta, rtol=0, atol=1e-5 * np.abs(theta).max())


def test_a_policy_that_ignores_the_leader_is_not_admissible():
    text = EXAMPLE.read_text().replace(
        'g = [["0"], ["1"]]\ninitial = [0.5, 0.3]',
        'g = [["0"], ["1"]]\ninitial = [0.5, 0.3]\npolicy = ["-v"]',
    )
    text = text.replace("initial = [-0.4, 0.1]", 'initial = [-0.4, 0.1]\npolicy = ["-v"]')
    text = text.replace("initial = [0.2, -0.6]", 'initial = [0.2, -0.6]\npolicy = ["-v"]')
    import tomllib

    problem = problem_from_dict(tomllib.loads(text))
    result, _ = run_pi(problem)
    assert result.status == "not_admissible"
    assert "does not follow the leader" in result.message and "x_i - x_0" in result.message


def test_a_nonlinear_leader_has_no_lq_reference_and_a_linear_one_does():
    agent = AgentModel.linear(A, [[0.0], [1.0]])
    wobbly = LeaderModel.from_strings(["p", "v"], ["v", "-sin(p)"], [0.3, 0.0])
    ocp = NetworkOCP.build([agent], [[1]], pinning=[1.0], leader_model=wobbly)
    assert linear_network(ocp) is None
    round_ = LeaderModel.from_strings(["p", "v"], ["v", "-p"], [0.3, 0.0])
    lq = linear_network(NetworkOCP.build([agent], [[1]], pinning=[1.0], leader_model=round_))
    assert lq is not None and np.array_equal(lq.leader_matrix, A)


@pytest.mark.parametrize(
    ("leader", "key", "expected"),
    [
        ('f = ["v"]\nx0 = [1.0, 0.0]', "leader_signal.f", "expected a list of 2 expressions"),
        ('f = ["v", "-t"]\nx0 = [1.0, 0.0]', "leader_signal.f[1]", "t"),
        ('f = ["v", "-p"]', "leader_signal.x0", "missing"),
        ('f = ["v", "-p"]\nx0 = [1.0]', "leader_signal.x0", "expected"),
        (
            'state = ["p", "p2", "q"]\nf = ["v", "-p"]\nx0 = [1, 0]',
            "leader_signal.state",
            "expected a list of 2 variable names",
        ),
        ('state = ["a", "b"]\nx0 = ["1", "0"]', "leader_signal.state", "only with `f`"),
        ('f = ["v", "-p"]\nx0 = [1.0, nan]', "leader_signal.x0", "finite"),
    ],
)
def test_bad_leader_dynamics_exit_2_naming_the_key(tmp_path, capsys, leader, key, expected):
    text = EXAMPLE.read_text()
    start = text.index("[leader_signal]")
    end = text.index("[[agents]]")
    path = tmp_path / "p.toml"
    path.write_text(text[:start] + "[leader_signal]\n" + leader + "\n\n" + text[end:])
    assert main(["pi", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err and expected in err, err
