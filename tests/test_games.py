"""Shared-state multi-player games (Vamvoudakis & Lewis, Automatica 2011): the
``[game]`` file, policy iteration on the coupled HJ equations, collocation best responses and
the epsilon-Nash report, against a closed-form value (converse HJB, checked here with sympy)
and coupled algebraic Riccati equations solved here (scipy Lyapunov iterations)."""

import json

import numpy as np
import pytest
import scipy.linalg as sla
import sympy
from conftest import cli_learn, cli_record, lyapunov_nash

from optcoord.cli import main
from optcoord.io.examples import example_path
from optcoord.io.problem_file import load_any

CONVERSE = example_path("game_converse_hjb.toml")
LINEAR = example_path("game_linear.toml")


def test_the_converse_game_solves_its_coupled_hj_equations_in_sympy():
    """Written here from the equations: H_k = x^T Q_k x + sum_j u_j^T R_kj u_j
    + dV_k/dx (f + sum_j g_j u_j) with u_j = -1/2 R_jj^-1 g_j^T dV_j/dx vanishes identically,
    and the file's f is this f."""
    x1, x2 = sympy.symbols("x1 x2", real=True)
    x = sympy.Matrix([x1, x2])
    f = sympy.Matrix(
        [
            -x1 + x2,
            -x1 / 2
            - x2 / 2
            + x2 * (sympy.cos(2 * x1) + 2) ** 2 / 2
            + x2 * (sympy.sin(4 * x1**2) + 2) ** 2 / 4,
        ]
    )
    g = [sympy.Matrix([0, sympy.cos(2 * x1) + 2]), sympy.Matrix([0, sympy.sin(4 * x1**2) + 2])]
    q = [sympy.eye(2), sympy.eye(2) / 2]
    r = [[1, 2], [sympy.Rational(1, 2), 1]]
    v = [x1**2 / 2 + x2**2, x1**2 / 4 + x2**2 / 2]
    grad = [sympy.Matrix([vk]).jacobian(x).T for vk in v]
    u = [-(g[j].T * grad[j])[0, 0] / (2 * r[j][j]) for j in range(2)]
    for k in range(2):
        h = (x.T * q[k] * x)[0, 0] + sum(r[k][j] * u[j] ** 2 for j in range(2))
        h += (grad[k].T * (f + g[0] * u[0] + g[1] * u[1]))[0, 0]
        assert sympy.simplify(sympy.expand(h)) == 0
    game = load_any(CONVERSE)
    _, f_file, g_file = game.sympy_model()
    for a, b in zip(
        list(f_file) + list(g_file[0]) + list(g_file[1]),
        list(f) + list(g[0]) + list(g[1]),
        strict=True,
    ):
        assert sympy.simplify(a - b) == 0


def test_policy_iteration_learns_the_converse_values_back(tmp_path):
    assert main(["pi", str(CONVERSE), "--out", str(tmp_path / "pi")]) == 0
    data = json.loads((tmp_path / "pi" / "pi.json").read_text())
    assert data["problem"] == "game" and data["status"] == "converged"
    assert "agents" not in data and [p["player"] for p in data["players"]] == [0, 1]
    players = data["players"]
    assert players[0]["basis"] == ["x1**2", "x1*x2", "x2**2"]
    assert [v[0] for v in players[0]["variables"]] == ["x1", "x2"]
    np.testing.assert_allclose(players[0]["theta"], [0.5, 0.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(players[1]["theta"], [0.25, 0.0, 0.5], atol=1e-9)


def test_the_optimality_report_of_the_converse_game_has_no_gap(tmp_path):
    assert main(["optimality", str(CONVERSE), "--out", str(tmp_path / "o")]) == 0
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["nash_gap"]["holds"] and report["converged"]["holds"]
    x0 = np.array([0.5, -0.3])
    exact = [x0[0] ** 2 / 2 + x0[1] ** 2, x0[0] ** 2 / 4 + x0[1] ** 2 / 2]
    for row, value in zip(report["iterations"][-1]["agents"], exact, strict=True):
        assert row["claimed"] == pytest.approx(value, rel=1e-9)
        assert row["actual"] == pytest.approx(value, rel=1e-7)
        assert row["best_response"] == pytest.approx(value, rel=1e-6)
        assert row["hjb_max"] < 1e-8
        assert row["nash_value"] is None  # nonlinear: no LQ reference


def test_a_linear_game_equals_the_coupled_riccati_solution(tmp_path):
    assert main(["optimality", str(LINEAR), "--out", str(tmp_path / "o")]) == 0
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    a = np.array([[-1.0, 1.0], [0.0, -1.0]])
    bs = [np.array([[0.0], [1.0]]), np.array([[1.0], [0.5]])]
    ms = [np.eye(2), np.diag([2.0, 0.5])]
    rs = [[np.eye(1), 0.5 * np.eye(1)], [0.25 * np.eye(1), np.eye(1)]]
    p0 = sla.solve_continuous_are(a, np.hstack(bs), np.eye(2), np.eye(2))
    _, ps = lyapunov_nash(a, bs, ms, rs, [bs[0].T @ p0, bs[1].T @ p0])
    x0 = np.array([0.5, -0.3])
    for row, p in zip(report["iterations"][-1]["agents"], ps, strict=True):
        assert row["claimed"] == pytest.approx(x0 @ p @ x0, rel=1e-8)
        assert row["nash_value"] == pytest.approx(x0 @ p @ x0, rel=1e-9)
        assert row["riccati_best_response"] == pytest.approx(x0 @ p @ x0, rel=1e-8)
    assert report["nash_gap"]["holds"]


GOOD = {
    "state": ["x1", "x2"],
    "f": ["-x1", "-x2"],
    "players": [{"g": [["0"], ["1"]], "Q": 1.0, "R": [1.0]}],
}


@pytest.mark.parametrize(
    ("change", "key", "expected"),
    [
        ({"state": None}, "game.state", "missing"),
        ({"f": ["-x1"]}, "game.f", "expected a list of 2 expression strings"),
        ({"f": ["-x1", "-y"]}, "game.f[1]", "y"),
        ({"players": []}, "game.players", "non-empty list"),
        ({"players": [{"g": [["0"]], "R": [1.0]}]}, "game.players[0].g", "expected 2 lists"),
        ({"players": [{"g": [["0"], ["1"]], "R": [1.0, 1.0]}]}, "game.players[0].R", "1 weights"),
        ({"players": [{"g": [["0"], ["1"]], "R": [0.0]}]}, "game.players[0].R[0]", "definite"),
        (
            {"players": [{"g": [["0"], ["1"]], "Q": [[1, 2], [0, 1]]}]},
            "game.players[0].Q",
            "symmetric",
        ),
        (
            {"players": [{"g": [["0"], ["1"]], "policy": ["-x2", "0"]}]},
            "game.players[0].policy",
            "1 expression",
        ),
        ({"players": [{"g": [["0"], ["1"]], "u": 1}]}, "game.players[0].u", "unknown key"),
        ({"initial": [1.0]}, "game.initial", "expected a list of 2"),
    ],
)
def test_bad_game_files_exit_2_naming_the_key(tmp_path, capsys, change, key, expected):
    game = {**GOOD, **{k: v for k, v in change.items() if v is not None}}
    for k, v in change.items():
        if v is None:
            game.pop(k)
    path = tmp_path / "g.json"
    path.write_text(json.dumps({"game": game}))
    assert main(["pi", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err and expected in err, err


def test_a_game_file_given_to_a_network_command_exits_2(tmp_path, capsys):
    assert main(["check", "completeness", str(LINEAR)]) == 2
    err = capsys.readouterr().err
    assert "game" in err and "has no network" in err


def test_a_game_cost_bug_planted_in_optcoord_is_caught_by_verify(monkeypatch, tmp_path):
    """The learner forgets the other player's input in each cost (R_kj, j != k): its world is
    self-consistent, verify prices the policies with the file's cost and the gap appears."""
    from optcoord.optimal.games.game_ocp import GameOCP

    original = GameOCP.running_cost

    def own_input_only(self, k, x, u_k, inputs=None):
        return original(self, k, x, u_k, [u_k if j == k else 0 * v for j, v in enumerate(inputs)])

    monkeypatch.setattr(GameOCP, "running_cost", own_input_only)
    main(["optimality", str(CONVERSE), "--out", str(tmp_path / "o")])
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert not report["nash_gap"]["holds"]
    last = report["iterations"][-1]["agents"]
    assert max(abs(r["actual"] - r["claimed"]) / r["actual"] for r in last) > 0.05


def test_games_learn_from_records_without_f_or_g(tmp_path):
    """`optcoord record` on a game file writes one "agent" (the shared state) with every
    player's inputs; off-policy learning reads only the record and the costs: the converse
    game's values come back within 1e-6, the linear game's equal model-based PI's."""
    rec, out = tmp_path / "c.npz", tmp_path / "c"
    assert cli_record(CONVERSE, rec, "--horizon", "10", "--dt", "0.002", "--episodes", "3") == 0
    data = np.load(rec)
    assert data["x"].shape == (15003, 1, 2) and data["u"].shape == (15003, 1, 2)
    assert cli_learn(CONVERSE, rec, out, "--quadrature", "simpson") == 0
    learned = json.loads((out / "pi.json").read_text())
    assert learned["problem"] == "game" and learned["status"] == "converged"
    np.testing.assert_allclose(learned["players"][0]["theta"], [0.5, 0.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(learned["players"][1]["theta"], [0.25, 0.0, 0.5], atol=1e-6)
    rec, out = tmp_path / "l.npz", tmp_path / "l"
    assert cli_record(LINEAR, rec, "--horizon", "10", "--dt", "0.005", "--episodes", "3") == 0
    assert cli_learn(LINEAR, rec, out, "--quadrature", "simpson") == 0
    assert main(["pi", str(LINEAR), "--out", str(tmp_path / "m")]) == 0
    model = json.loads((tmp_path / "m" / "pi.json").read_text())["players"]
    for a, b in zip(json.loads((out / "pi.json").read_text())["players"], model, strict=True):
        np.testing.assert_allclose(a["theta"], b["theta"], rtol=1e-6)


def test_learning_a_game_refuses_what_it_cannot_do(tmp_path, capsys):
    rec = tmp_path / "l.npz"
    assert cli_record(LINEAR, rec, "--horizon", "2") == 0
    out = str(tmp_path / "o")
    assert (
        main(["pi", str(LINEAR), "--data", str(rec), "--algorithm", "q-learning", "--out", out])
        == 2
    )
    assert "--algorithm" in capsys.readouterr().err
    wide = {
        **GOOD,
        "players": [
            GOOD["players"][0],
            {"g": [["0", "1"], ["1", "0"]], "R": [0.0, [[1, 0], [0, 1]]]},
        ],
    }
    wide["players"][0] = {**wide["players"][0], "R": [1.0, [[0, 0], [0, 0]]]}
    path = tmp_path / "w.json"
    path.write_text(json.dumps({"game": wide}))
    assert main(["pi", str(path), "--data", str(rec), "--out", out]) == 2
    err = capsys.readouterr().err
    assert "inputs of one size" in err and len(err.strip().splitlines()) == 1, err
