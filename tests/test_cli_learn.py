"""`optcoord pi FILE --data REC`: learning from a user's record through the command line."""

import json

import control
import numpy as np
import pytest

from optcoord.cli import main
from optcoord.io.records import write_record

PROBLEM = """
[network]
matrices = [[[1]]]
leader = [1.0]

[[agents]]
state = ["p", "v"]
input = ["u"]
f = ["v", "p - v"]
g = [["0"], ["1"]]
policy = ["-3*p - 2*v"]

[cost]
Q = 1.0
R = 1.0
"""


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
