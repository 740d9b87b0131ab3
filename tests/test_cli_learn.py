"""`optcoord pi FILE --data REC`: learning from a user's record through the command line."""

import json

import control
import numpy as np
import pytest

from optcoord.cli import main
from optcoord.io.examples import example_path
from optcoord.io.records import write_record
from tests.test_cli_pi import CONVERSE

# the shipped problem without its initial states (the tests that need them add them)
PROBLEM = example_path("unstable_agent.toml").read_text().replace("initial = [1.0, -1.0]\n", "")


@pytest.fixture
def files(tmp_path):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_off_policy import K0, A, B, record_of

    problem = tmp_path / "agent.toml"
    problem.write_text(PROBLEM)
    rec = tmp_path / "rec.csv"
    write_record(rec, record_of(A, [B], [K0], [1.0, -1.0], horizon=6.0))
    return problem, rec


def test_a_record_gives_the_riccati_value_and_its_diagnostics(files, tmp_path, capsys):
    problem, rec = files
    out = tmp_path / "learned"
    args = ["pi", str(problem), "--data", str(rec), "--quadrature", "simpson", "--out", str(out)]
    assert main(args) == 0
    assert capsys.readouterr().out.startswith("CONVERGED: ")
    info = json.loads((out / "pi.json").read_text())
    assert info["algorithm"] == "off-policy" and info["record"] == str(rec)
    a = np.array([[0.0, 1.0], [1.0, -1.0]])
    p = control.care(a, np.array([[0.0], [1.0]]), np.eye(2), np.eye(1))[0]
    agent = info["agents"][0]
    assert agent["basis"] == ["(-l_0 + x0_0)**2", "(-l_0 + x0_0)*(-l_1 + x0_1)", "(-l_1 + x0_1)**2"]
    np.testing.assert_allclose(agent["theta"], [p[0, 0], 2 * p[0, 1], p[1, 1]], atol=1e-7)
    last = info["history"][-1]["agents"][0]
    assert last["rank"] == last["unknowns"] == 5 and last["informative_share"] == 1.0


@pytest.mark.parametrize(
    ("edit", "fragment"),
    [
        (
            lambda text: text.replace("episode,t,agent,x0,x1,u0", "episode,t,agent,x0,u0"),
            "row 2: expected 5 fields, got 6",
        ),
        (lambda text: text.replace("0,0.0,0,1.0", "0,0.0,0,nan", 1), "row 2: expected finite"),
    ],
)
def test_a_bad_record_is_exit_2_with_one_line(files, tmp_path, capsys, edit, fragment):
    problem, rec = files
    rec.write_text(edit(rec.read_text()))
    status = main(["pi", str(problem), "--data", str(rec), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert status == 2 and str(rec) in err and fragment in err and "\n" not in err
    assert not (tmp_path / "o").exists()


def test_a_record_of_other_agents_is_refused(files, tmp_path, capsys):
    problem, rec = files
    problem.write_text(
        PROBLEM.replace("[[1]]", "[[1, 0], [1, 1]]")
        .replace("[1.0]", "[1.0, 0.0]")
        .replace("[[agents]]", "[[agents]]\ncount = 2")
    )
    status = main(["pi", str(problem), "--data", str(rec), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert status == 2 and "the problem has 2 agents, the record 1" in err


def test_recorded_inputs_are_the_policy_plus_the_probe_and_solve_the_dynamics(files, tmp_path):
    """`optcoord record`: x(t_{k+1}) - x(t_k) is the integral of A x + B u over the step (the
    true model, written here), within the trapezoid rule's O(h^3); without noise u is exactly
    the file's policy -3 p - 2 v."""
    from optcoord.io.records import read_record

    problem, _ = files
    a, b = np.array([[0.0, 1.0], [1.0, -1.0]]), np.array([0.0, 1.0])
    for noise in (0.0, 0.5):
        out = tmp_path / f"made{noise}.npz"
        argv = ["record", str(problem), "--out", str(out), "--horizon", "2", "--dt", "0.001"]
        assert main([*argv, "--noise", str(noise), "--episodes", "2"]) == 0
        rec = read_record(out)
        assert rec.x.shape == (2 * 2001, 1, 2) and len(rec.episodes()) == 2
        np.testing.assert_array_equal(rec.leader, np.zeros((4002, 2)))  # pinned, leader at 0
        for part in rec.episodes():
            x, u = rec.x[part, 0], rec.u[part, 0, 0]
            rate = x @ a.T + u[:, None] * b
            step = 0.5 * (rate[1:] + rate[:-1]) * 0.001
            assert np.abs(np.diff(x, axis=0) - step).max() < 2e-6 * (1 + np.abs(x).max())
            policy = -3 * x[:, 0] - 2 * x[:, 1]
            if noise == 0.0:
                np.testing.assert_allclose(u, policy, atol=1e-12)
            else:
                assert np.abs(u - policy).max() > 0.5  # probed


def test_record_then_learn_reaches_the_riccati_value(files, tmp_path, capsys):
    """The whole path of a user without f and g at learning time: record, then pi --data."""
    problem, _ = files
    rec = tmp_path / "made.csv"
    argv = ["record", str(problem), "--out", str(rec), "--horizon", "6", "--dt", "0.001"]
    assert main(argv) == 0
    out = tmp_path / "learned"
    argv = ["pi", str(problem), "--data", str(rec), "--quadrature", "simpson", "--out", str(out)]
    assert main(argv) == 0
    theta = json.loads((out / "pi.json").read_text())["agents"][0]["theta"]
    a = np.array([[0.0, 1.0], [1.0, -1.0]])
    p = control.care(a, np.array([[0.0], [1.0]]), np.eye(2), np.eye(1))[0]
    np.testing.assert_allclose(theta, [p[0, 0], 2 * p[0, 1], p[1, 1]], atol=1e-6)


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--dt", "20"], "--dt: got 20.0"),
        (["--noise", "-1"], "--noise: got -1.0"),
        (["--out", "nowhere/rec.npz"], "does not exist"),
        (["--out", "rec.txt"], "ending in .npz or .csv"),
    ],
)
def test_bad_record_settings_are_exit_2_before_any_work(
    files, tmp_path, capsys, extra, fragment, monkeypatch
):
    problem, _ = files
    monkeypatch.chdir(tmp_path)
    status = main(["record", str(problem), "--out", "rec.npz", *extra])
    err = capsys.readouterr().err.strip()
    assert status == 2 and fragment in err and "\n" not in err


def test_an_existing_record_is_kept_unless_forced(files, tmp_path, capsys):
    problem, rec = files
    before = rec.read_bytes()
    assert main(["record", str(problem), "--out", str(rec), "--horizon", "1"]) == 2
    assert "exists" in capsys.readouterr().err and rec.read_bytes() == before
    assert main(["record", str(problem), "--out", str(rec), "--horizon", "1", "--force"]) == 0
    assert rec.read_bytes() != before


UNKNOWN = PROBLEM.replace('f = ["v", "p - v"]\ng = [["0"], ["1"]]\n', 'model = "unknown"\n')


def test_without_f_and_g_a_network_a_cost_and_a_record_give_the_policy(files, tmp_path, capsys):
    """The issue's first 'done when': the learner's problem file has no model at all."""
    _, rec = files
    assert 'model = "unknown"' in UNKNOWN and "f = " not in UNKNOWN
    problem = tmp_path / "unknown.toml"
    problem.write_text(UNKNOWN)
    out = tmp_path / "learned"
    argv = ["pi", str(problem), "--data", str(rec), "--quadrature", "simpson", "--out", str(out)]
    assert main(argv) == 0
    agent = json.loads((out / "pi.json").read_text())["agents"][0]
    a = np.array([[0.0, 1.0], [1.0, -1.0]])
    p = control.care(a, np.array([[0.0], [1.0]]), np.eye(2), np.eye(1))[0]
    np.testing.assert_allclose(agent["theta"], [p[0, 0], 2 * p[0, 1], p[1, 1]], atol=1e-7)
    np.testing.assert_allclose(np.array(agent["policy_weights"]) / 2, [p[1]], atol=1e-6)
    assert agent["policy_features"] == ["x0_0", "x0_1"]


@pytest.mark.parametrize(
    "argv",
    [
        ["pi", "{f}", "--out", "{o}"],
        ["optimality", "{f}", "--out", "{o}"],
        ["record", "{f}", "--out", "{o}.npz"],
        ["synth", "gains", "{f}", "--out", "{o}"],
    ],
)
def test_commands_that_need_the_model_refuse_an_unknown_one(tmp_path, capsys, argv):
    problem = tmp_path / "unknown.toml"
    problem.write_text(UNKNOWN.replace("[cost]", "initial = [0.5, 0.0]\n[cost]"))
    out = tmp_path / "o"
    status = main([a.format(f=problem, o=out) for a in argv])
    err = capsys.readouterr().err.strip()
    assert status == 2 and "agents[0].model" in err and "\n" not in err, err
    assert not out.exists()


@pytest.mark.parametrize(
    ("edit", "key", "fragment"),
    [
        (lambda t: t.replace('"unknown"', '"learned"'), "agents[0].model", 'expected "unknown"'),
        (
            lambda t: t.replace('model = "unknown"', 'model = "unknown"\nf = ["v", "p"]'),
            "agents[0].f",
            "has no f and g",
        ),
        (lambda t: t.replace('input = ["u"]\n', ""), "agents[0].input", "needs state and input"),
        (
            lambda t: t.replace("[[agents]]", '[[agents]]\npreset = "single_integrator"'),
            "agents[0]",
            "either `preset`",
        ),
    ],
)
def test_a_malformed_unknown_agent_is_a_load_error(tmp_path, capsys, edit, key, fragment):
    problem = tmp_path / "bad.toml"
    problem.write_text(edit(UNKNOWN))
    status = main(["check", "completeness", str(problem)])
    err = capsys.readouterr().err.strip()
    assert status == 2 and key in err and fragment in err, err


@pytest.mark.parametrize(
    "command, edit, expected",
    [
        # without f and g no admissible policy can be chosen: the file must give one
        ("pi", ('policy = ["-3*p - 2*v"]\n', ""), "agents.policy: give every agent"),
        # the comparison's references need the model the learner did without
        ("optimality", ("[cost]", "initial = [1.0, -1.0]\n[cost]"), "agents[0].model"),
    ],
)
def test_an_unknown_agent_learns_only_what_needs_no_model(
    files, tmp_path, capsys, command, edit, expected
):
    _, rec = files
    problem = tmp_path / "unknown.toml"
    problem.write_text(UNKNOWN.replace(*edit))
    status = main([command, str(problem), "--data", str(rec), "--out", str(tmp_path / "o")])
    assert status == 2 and expected in capsys.readouterr().err


# the converse problem's agent without its model, with the multiplier its g needs
_MODEL = CONVERSE[CONVERSE.index("f = ") : CONVERSE.index("policy = ")]
CONVERSE_UNKNOWN = CONVERSE.replace(_MODEL, 'model = "unknown"\n').replace(
    'policy = ["-3*x2"]\n', 'policy = ["-3*x2"]\nmultipliers = ["cos(2*x1)"]\n'
)


def test_the_converse_hjb_agent_from_the_command_line(tmp_path, capsys):
    """Model-free from a problem file: the multiplier makes g(x)^T grad V representable, and
    the learned value is V* = x1^2/2 + x2^2."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_off_policy import converse_record

    rec = tmp_path / "converse.npz"
    write_record(rec, converse_record())
    problem = tmp_path / "converse.toml"
    problem.write_text(CONVERSE_UNKNOWN)
    out = tmp_path / "learned"
    argv = ["pi", str(problem), "--data", str(rec), "--quadrature", "simpson", "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr()
    agent = json.loads((out / "pi.json").read_text())["agents"][0]
    np.testing.assert_allclose(agent["theta"], [0.5, 0.0, 1.0], atol=1e-6)
    assert "x0_1*cos(2*x0_0)" in agent["policy_features"]


def test_a_multiplier_is_an_expression_of_the_agents_own_names(tmp_path, capsys):
    problem = tmp_path / "bad.toml"
    problem.write_text(CONVERSE_UNKNOWN.replace('"cos(2*x1)"', '"cos(2*y)"'))
    assert main(["check", "completeness", str(problem)]) == 2
    err = capsys.readouterr().err
    assert "agents[0].multipliers[0]" in err and "y" in err


def test_on_policy_evaluation_of_an_unprobed_record_from_the_command_line(files, tmp_path, capsys):
    """`--algorithm on-policy` on a record made by the file's own policy (no probing): the
    value of u = -3 p - 2 v (a Lyapunov equation) and its improvement; a probed record is
    `not_on_policy`, exit 1."""
    problem, _ = files
    rec = tmp_path / "onpolicy.npz"
    argv = ["record", str(problem), "--out", str(rec), "--noise", "0", "--episodes", "3"]
    assert main([*argv, "--horizon", "4", "--dt", "0.001", "--seed", "2"]) == 0
    out = tmp_path / "evaluated"
    argv = ["pi", str(problem), "--data", str(rec), "--algorithm", "on-policy"]
    assert main([*argv, "--quadrature", "simpson", "--out", str(out)]) == 0
    info = json.loads((out / "pi.json").read_text())
    a, b, k = np.array([[0.0, 1.0], [1.0, -1.0]]), np.array([[0.0], [1.0]]), np.array([[3.0, 2.0]])
    p = control.lyap((a - b @ k).T, np.eye(2) + k.T @ k)
    agent = info["agents"][0]
    assert info["algorithm"] == "on-policy" and info["status"] == "evaluated"
    np.testing.assert_allclose(agent["theta"], [p[0, 0], 2 * p[0, 1], p[1, 1]], rtol=1e-6)
    assert len(agent["improved_policy"]) == 1
    probed = tmp_path / "probed.npz"
    assert main(["record", str(problem), "--out", str(probed), "--horizon", "2"]) == 0
    capsys.readouterr()
    argv = ["pi", str(problem), "--data", str(probed), "--algorithm", "on-policy"]
    assert main([*argv, "--out", str(tmp_path / "o2")]) == 1
    assert capsys.readouterr().out.startswith("NOT_ON_POLICY: agent 0: the record was not made")


def test_optimality_compares_the_learned_policy_with_the_best_response(files, tmp_path, capsys):
    """The issue's "through `optimality`": the policy learned from a record against the
    best response of the model (collocation / Riccati) - an epsilon-Nash gap of zero."""
    problem, rec = files
    problem.write_text(PROBLEM.replace("[cost]", "initial = [1.0, -1.0]\n[cost]"))
    out = tmp_path / "report"
    assert main(["optimality", str(problem), "--data", str(rec), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("learning from the record: CONVERGED")
    report = json.loads((out / "report.json").read_text())
    assert report["nash_gap"]["holds"] and report["nash_gap"]["margin"] > 0
    assert abs(report["nash_gap"]["witness"]["largest_gap"]) < 1e-6


Q_PROBLEM = UNKNOWN.replace('"-3*p - 2*v"', '"-2*p - 3*v"').replace("R = 1.0", "R = 0.5")


def test_q_learning_from_a_log_file_gives_the_discounted_dare_gain(tmp_path, capsys):
    """`pi --data LOG --algorithm q-learning`: a CSV log of steps of x+ = A x + B u (made here)
    and a problem file without the model give the discounted DARE gain of python-control."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_q_from_record import GAMMA, discounted_best_response, log

    a, b = np.array([[1.0, 0.1], [0.0, 1.02]]), np.array([[0.0], [0.1]])
    rec = tmp_path / "log.csv"
    write_record(rec, log(a, [b], np.array([[2.0, 3.0]])))
    problem = tmp_path / "q.toml"
    problem.write_text(Q_PROBLEM)
    out = tmp_path / "q"
    argv = ["pi", str(problem), "--data", str(rec), "--algorithm", "q-learning"]
    assert main([*argv, "--gamma", str(GAMMA), "--out", str(out)]) == 0
    info = json.loads((out / "pi.json").read_text())
    _, k = discounted_best_response(a, b, np.eye(2), 0.5 * np.eye(1))
    assert info["algorithm"] == "q-learning" and info["status"] == "converged"
    np.testing.assert_allclose(info["gain"], k, rtol=1e-8)
    problem.write_text(Q_PROBLEM.replace('"-2*p - 3*v"', '"-2*p - 3*v**3"'))
    status = main([*argv, "--out", str(tmp_path / "q2")])
    assert status == 2 and "needs linear policies" in capsys.readouterr().err


@pytest.mark.parametrize("dt", [0.002, 0.01])
def test_the_defaults_learn_a_noise_free_record_to_1e_5(tmp_path, capsys, dt):
    """Simpson on 10 steps per interval by default: at the sample rates of the docs (2 ms, and
    10 ms as `optcoord record` writes) the value is within 1e-5 of python-control's care."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_off_policy import K0, A, B, record_of

    problem, rec = tmp_path / "agent.toml", tmp_path / "rec.npz"
    problem.write_text(PROBLEM)
    write_record(rec, record_of(A, [B], [K0], [1.0, -1.0], horizon=10.0, dt=dt))
    assert main(["pi", str(problem), "--data", str(rec), "--out", str(tmp_path / "o")]) == 0
    info = json.loads((tmp_path / "o" / "pi.json").read_text())
    assert (info["quadrature"], info["samples_per_interval"]) == ("simpson", 10)
    p = control.care(A, B, np.eye(2), np.eye(1))[0]
    expected = np.array([p[0, 0], 2 * p[0, 1], p[1, 1]])
    error = np.abs(np.array(info["agents"][0]["theta"]) - expected).max() / np.abs(expected).max()
    assert error < 1e-5, error


@pytest.mark.parametrize(
    ("flags", "fragment"),
    [
        (["--interval", "5"], "--interval: samples_per_interval: simpson needs an even number"),
        (["--tolerance", "0"], "--tolerance: evaluation_tolerance: expected a number in (0, 1)"),
        (["--interval", "0"], "--interval: samples_per_interval: expected >= 1"),
    ],
)
def test_bad_integration_settings_are_exit_2_naming_the_flag(
    files, tmp_path, capsys, flags, fragment
):
    problem, rec = files
    argv = ["pi", str(problem), "--data", str(rec), *flags, "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err and "\n" not in err
    assert not (tmp_path / "o").exists()


def test_the_tolerance_decides_converged(files, tmp_path, capsys):
    """The trapezoid's integrals of this 1 ms record leave interval-equation residuals that pass
    the default tolerance 1e-3 and fail 1e-9: then the status says the evaluation is not
    solved, never converged."""
    problem, rec = files
    base = ["pi", str(problem), "--data", str(rec), "--quadrature", "trapezoid"]
    assert main([*base, "--out", str(tmp_path / "a")]) == 0
    assert main([*base, "--tolerance", "1e-9", "--out", str(tmp_path / "b")]) == 1
    info = json.loads((tmp_path / "b" / "pi.json").read_text())
    assert info["status"] == "evaluation_inaccurate" and "> 1e-09" in info["message"]


def test_a_record_without_excitation_writes_nulls_not_nan(tmp_path, capsys):
    problem, rec = tmp_path / "agent.toml", tmp_path / "rec.npz"
    problem.write_text(PROBLEM.replace("[cost]", "initial = [1.0, -1.0]\n[cost]"))
    assert main(["record", str(problem), "--out", str(rec), "--noise", "0", "--horizon", "4"]) == 0
    assert main(["pi", str(problem), "--data", str(rec), "--out", str(tmp_path / "o")]) == 1
    text = (tmp_path / "o" / "pi.json").read_text()
    info = json.loads(text)
    assert info["status"] == "excitation_lost" and '"nan"' not in text
    assert info["agents"][0]["theta"] is None
    assert info["history"][0]["agents"][0]["residual"] is None


@pytest.mark.parametrize(
    ("options", "flag"),
    [
        ({"quadrature": "midpoint"}, "--quadrature"),
        ({"state_noise": -1.0}, "--state-noise"),
        ({"tolerance": 2.0}, "--tolerance"),
        ({"interval": 3}, "--interval"),
    ],
)
def test_a_job_given_bad_learning_options_names_their_flag(options, flag):
    """A script or campaign task gives the options without the parser's choices: each refusal
    names the flag it stands for."""
    from optcoord.errors import SpecError
    from optcoord.jobs.learn import record_settings

    with pytest.raises(SpecError) as info:
        record_settings(options)
    assert info.value.key == flag
