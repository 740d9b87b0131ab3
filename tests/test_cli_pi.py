import json

import numpy as np
import pytest
import sympy

from optcoord.cli import main
from optcoord.io.examples import example_path

CONVERSE = """
[network]
matrices = [[[1]]]
leader = [1.0]

[[agents]]
state = ["x1", "x2"]
input = ["u"]
f = ["-x1 + x2", "-0.5*x1 - 0.5*x2*(1 - (cos(2*x1) + 2)**2)"]
g = [["0"], ["cos(2*x1) + 2"]]
policy = ["-3*x2"]

[cost]
Q = 1.0
R = 1.0
"""


def test_pi_on_the_converse_problem_writes_the_contract(tmp_path, capsys):
    path = tmp_path / "converse.toml"
    path.write_text(CONVERSE)
    out = tmp_path / "pi"
    assert main(["pi", str(path), "--basis", "quadratic", "--out", str(out)]) == 0
    data = json.loads((out / "pi.json").read_text())
    assert data["status"] == "converged" and data["iterations"] >= 2
    assert data["initial_policy"] == "the problem file's `policy`"
    agent = data["agents"][0]
    names = [v[0] for v in agent["variables"]]
    assert [v[1] for v in agent["variables"]] == [0, 0, -1, -1]  # the leader is agent -1
    # the basis strings parse with sympy; with the leader at 0 they evaluate V* = x1^2/2 + x2^2
    symbols = sympy.symbols(names)
    v = sum(
        t * sympy.sympify(b, locals=dict(zip(names, symbols, strict=True)))
        for t, b in zip(agent["theta"], agent["basis"], strict=True)
    )
    point = {symbols[0]: 0.3, symbols[1]: -0.7, symbols[2]: 0.0, symbols[3]: 0.0}
    assert float(v.subs(point)) == pytest.approx(0.5 * 0.09 + 0.49, abs=1e-6)
    assert len(data["history"]) == data["iterations"]
    assert {"theta", "rank", "condition", "residual_norm", "probe_values"} <= set(
        data["history"][0]["agents"][0]
    )
    assert (out / "convergence.png").stat().st_size > 1000


def test_pi_non_admissible_policy_exits_1_with_the_reason(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(CONVERSE.replace('policy = ["-3*x2"]', 'policy = ["3*x2"]'))
    assert main(["pi", str(path), "--out", str(tmp_path / "o")]) == 1
    out = capsys.readouterr().out
    assert "NOT_ADMISSIBLE" in out and "real part" in out
    assert json.loads((tmp_path / "o" / "pi.json").read_text())["status"] == "not_admissible"


@pytest.mark.parametrize("example", ["report_mpi_ring.toml", "report_mpi_nonlinear.toml"])
@pytest.mark.parametrize("basis", ["report", "quadratic", "polynomial", "rbf"])
@pytest.mark.parametrize("method", ["model", "data"])
def test_pi_on_the_reports_examples(tmp_path, example, basis, method, capsys):
    out = tmp_path / f"{basis}-{method}"
    status = main(
        [
            "pi",
            str(example_path(example)),
            "--basis",
            basis,
            "--method",
            method,
            "--out",
            str(out),
        ]
    )
    data = json.loads((out / "pi.json").read_text())
    # On the ring every V_i depends on all three agents (agent i's cost involves x_{i+1}, whose
    # motion involves x_{i+2}), and these bases see agent i's neighbourhood only: no weights
    # solve the evaluation equation, so the weights may stop but `converged` cannot be earned.
    assert status == 1 and not data["success"]
    assert data["status"] == "evaluation_inaccurate"
    last = data["history"][-1]["agents"]
    assert max(a["relative_residual"] for a in last) > 0.05
    assert all(np.all(np.isfinite(a["theta"])) for a in data["agents"])


@pytest.mark.parametrize(
    ("text", "key"),
    [
        (CONVERSE.replace("[cost]\nQ = 1.0\nR = 1.0\n", ""), "agents"),
        (CONVERSE.replace('policy = ["-3*x2"]', 'policy = ["-3*x3"]'), "agents[0].policy[0]"),
        (CONVERSE.replace("matrices = [[[1]]]", "matrices = [[[1]], [[1]]]"), "network.matrices"),
        (CONVERSE + '[leader_signal]\nx0 = ["sin(t)", "0"]\n', "leader_signal.x0"),
    ],
)
def test_pi_unusable_problems_exit_2(tmp_path, capsys, text, key):
    path = tmp_path / "p.toml"
    path.write_text(text)
    assert main(["pi", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0]
    assert not (tmp_path / "o").exists()


def test_neighbour_indexed_policy_from_the_file(tmp_path, capsys):
    text = """
[network]
matrices = [[[1, 1, 0], [0, 1, 1], [1, 0, 1]]]
[[agents]]
preset = "single_integrator"
count = 3
policy = ["-(x - x[1])"]
[cost]
Q = 1.0
R = 0.25
"""
    path = tmp_path / "ring.toml"
    path.write_text(text)
    # every agent follows agent 1 only: agent 1 then has no feedback (u_1 = -(x_1 - x_1) = 0)
    assert main(["pi", str(path), "--out", str(tmp_path / "o")]) in (0, 1)
    data = json.loads((tmp_path / "o" / "pi.json").read_text())
    assert data["initial_policy"] == "the problem file's `policy`"


def test_optimality_report_on_the_converse_problem(tmp_path, capsys):
    path = tmp_path / "converse.toml"
    path.write_text(
        CONVERSE.replace('policy = ["-3*x2"]', 'policy = ["-3*x2"]\ninitial = [0.5, -0.3]')
    )
    out = tmp_path / "report"
    assert main(["optimality", str(path), "--out", str(out)]) == 0
    data = json.loads((out / "report.json").read_text())
    assert data["initial_states"] == [[0.5, -0.3]]
    final = data["iterations"][-1]["agents"][0]
    v_star = 0.5 * 0.25 + 0.09
    assert final["best_response"] == pytest.approx(v_star, rel=1e-5)
    assert final["claimed"] == pytest.approx(v_star, rel=1e-6)
    assert abs(final["gap"]) < 1e-5 and final["status"] == "Solve_Succeeded"
    assert data["nash_gap"]["holds"] and data["converged"]["holds"]
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 4 and f"{final['gap']:.3g}" in page
    # every number rounded: the claimed value to 6 digits, as its column says
    assert f"{final['claimed']:.6g}" in page and repr(final["claimed"]) not in page
    assert (out / "report.md").read_text().count("| Solve_Succeeded |") == len(data["iterations"])


def test_optimality_needs_initial_states(tmp_path, capsys):
    path = tmp_path / "converse.toml"
    path.write_text(CONVERSE)
    assert main(["optimality", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "initial" in capsys.readouterr().err


def test_on_the_directed_ring_the_full_information_basis_reaches_the_nash_values(tmp_path, capsys):
    """The report's ring of three single integrators: the values of its Nash equilibrium depend
    on every agent, so the neighbourhood bases end evaluation_inaccurate (saying what to try),
    and the quadratic bases over every agent converge to the coupled-Riccati Nash values of
    lq_oracles within 1e-6 (sampled at random states); learned from a noise-free record with
    the same flag, within 1e-4 (the flag reaches the learner too)."""
    ring = example_path("report_mpi_ring.toml")
    local = ["pi", str(ring), "--out", str(tmp_path / "local")]
    assert main(local) == 1
    assert "try --information full" in capsys.readouterr().out
    assert main(["pi", str(ring), "--information", "full", "--out", str(tmp_path / "full")]) == 0
    _assert_ring_nash(json.loads((tmp_path / "full" / "pi.json").read_text()), rel=1e-6)
    record = tmp_path / "ring.npz"
    assert (
        main(["record", str(ring), "--out", str(record), "--episodes", "4", "--horizon", "10"]) == 0
    )
    learned = ["pi", str(ring), "--data", str(record), "--information", "full"]
    assert main([*learned, "--out", str(tmp_path / "learned")]) == 0
    _assert_ring_nash(json.loads((tmp_path / "learned" / "pi.json").read_text()), rel=1e-4)


def _assert_ring_nash(info, rel):
    from optcoord.optimal.oracles.lq_oracles import LQNetwork, consensus_start, nash_equilibrium

    links = [[1, 1, 0], [0, 1, 1], [1, 0, 1]]
    net = LQNetwork.build([[[0.0]]] * 3, [[[1.0]]] * 3, links, q=1.0, r=0.25)
    nash = nash_equilibrium(net, consensus_start(net))
    assert nash.success
    rng = np.random.default_rng(0)
    for i, agent in enumerate(info["agents"]):
        assert {v[1] for v in agent["variables"]} == {0, 1, 2}
        names = sympy.symbols([v[0] for v in agent["variables"]])
        value = sympy.lambdify(
            names,
            sum(w * sympy.sympify(f) for w, f in zip(agent["theta"], agent["basis"], strict=True)),
        )
        for x in rng.normal(size=(5, 3)):
            point = [x[a] for _, a, _ in agent["variables"]]
            assert value(*point) == pytest.approx(x @ nash.values[i] @ x, rel=rel, abs=1e-9)


def test_pi_on_a_switching_network_says_what_to_do_instead(tmp_path, capsys):
    path = tmp_path / "switching.toml"
    path.write_text(
        "[network]\nmatrices = [[[1, 0], [1, 1]], [[1, 1], [0, 1]]]\ndwell = 0.1\n"
        '[[agents]]\npreset = "single_integrator"\ncount = 2\n[cost]\nQ = 1.0\nR = 1.0\n'
    )
    assert main(["pi", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "network.matrices" in err and "got 2: give one matrix" in err
    assert "`optcoord synth gains`" in err


def test_the_learned_values_are_printed_with_the_terms_they_weigh(tmp_path, capsys):
    ring = example_path("report_mpi_ring.toml")
    assert main(["pi", str(ring), "--information", "full", "--out", str(tmp_path / "o")]) == 0
    printed = capsys.readouterr().out.splitlines()
    info = json.loads((tmp_path / "o" / "pi.json").read_text())
    for i, agent in enumerate(info["agents"]):
        line = next(x for x in printed if x.startswith(f"  agent {i}: V_{i} = "))
        # each weight, to 6 digits, times its own term, in the order of pi.json
        terms = _top_level_terms(line.split(" = ", 1)[1])
        assert len(terms) == len(agent["theta"])
        for term, w, f in zip(terms, agent["theta"], agent["basis"], strict=True):
            weight, expression = term.split("*(", 1)
            assert float(weight) == pytest.approx(w, rel=1e-5)
            assert sympy.simplify(sympy.sympify(expression[:-1]) - sympy.sympify(f)) == 0


def _top_level_terms(text):
    """``a*(e1) + b*(e2) - c*(e3)`` as ["a*(e1)", "b*(e2)", "-c*(e3)"]: split at the signs
    outside every parenthesis."""
    terms, depth, start, sign = [], 0, 0, ""
    for k, ch in enumerate(text):
        depth += {"(": 1, ")": -1}.get(ch, 0)
        if depth == 0 and text[k : k + 3] in (" + ", " - "):
            terms.append(sign + text[start:k])
            start, sign = k + 3, "-" if text[k + 1] == "-" else ""
    return [*terms, sign + text[start:]]
