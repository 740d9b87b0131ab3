import json

import numpy as np
import pytest

from optcoord.cli import main

EXAMPLE_1 = """
[network]
matrices = [
  [[1, 0, 0], [1, 1, 0], [0, 0, 1]],
  [[1, 0, 1], [0, 1, 0], [0, 0, 1]],
  [[1, 0, 0], [0, 1, 0], [0, 1, 1]],
]
dwell = 0.1
periodic = true

[[agents]]
preset = "single_integrator"
count = 3
initial = [[0.01], [-0.01], [0.1]]
"""


@pytest.fixture
def problem(tmp_path):
    path = tmp_path / "ex1.toml"
    path.write_text(EXAMPLE_1)
    return path


def test_synth_gains_writes_the_documented_run_directory(problem, tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        main(
            ["synth", "gains", str(problem), "--theorem", "1", "--horizon", "10", "--out", str(out)]
        )
        == 0
    )
    with np.load(out / "run.npz") as run:
        t, x, tk, alpha = run["t"], run["x"], run["switch_times"], run["alpha"]
    assert x.shape == (t.size, 3, 1) and alpha.shape == (tk.size, 3, 3) and tk.size == 100
    info = json.loads((out / "run.json").read_text())
    for key in (
        "theorem",
        "objective",
        "final_state",
        "spread_final",
        "gain_conditions",
        "lyapunov",
    ):
        assert key in info
    assert info["theorem"] == 1 and info["objective"] == "balanced"
    assert info["gain_conditions"]["holds"] and info["lyapunov"]["holds"]
    # the spread written is max - min of the final state written
    assert info["spread_final"][0] == pytest.approx(np.ptp(x[-1, :, 0]), abs=1e-15)
    assert (out / "run.png").stat().st_size > 1000
    capsys.readouterr()
    assert main(["check", "gains", str(problem), str(out), "--json"]) == 0
    rechecked = json.loads(capsys.readouterr().out)
    assert rechecked["holds"] and rechecked["gain_conditions"]["holds"]


def test_standard_objective_runs_and_reports_the_violation(problem, tmp_path, capsys):
    out = tmp_path / "std"
    assert (
        main(
            [
                "synth",
                "gains",
                str(problem),
                "--theorem",
                "1",
                "--objective",
                "standard",
                "--horizon",
                "5",
                "--out",
                str(out),
            ]
        )
        == 1
    )
    info = json.loads((out / "run.json").read_text())
    assert not info["gain_conditions"]["holds"] and not info["lyapunov"]["holds"]
    assert info["spread_final"][0] == pytest.approx(0.01, abs=1e-12)
    capsys.readouterr()
    assert main(["check", "gains", str(problem), str(out), "--json"]) == 1
    verdicts = json.loads(capsys.readouterr().out)
    assert verdicts["gain_conditions"]["first_instant"] == 0


def test_check_gains_catches_a_tampered_run(problem, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["synth", "gains", str(problem), "--horizon", "2", "--out", str(out)]) == 0
    with np.load(out / "run.npz") as run:
        arrays = dict(run)
    arrays["alpha"][5] *= 50.0  # far above the Theorem 1 bound at instant 5
    np.savez(out / "run.npz", **arrays)
    capsys.readouterr()
    assert main(["check", "gains", str(problem), str(out), "--json"]) == 1
    verdicts = json.loads(capsys.readouterr().out)
    assert verdicts["gain_conditions"]["first_instant"] == 5


def write_run(directory, **arrays):
    directory.mkdir()
    base = {
        "t": np.array([0.0, 0.1]),
        "x": np.zeros((2, 3, 1)),
        "switch_times": np.array([0.0]),
        "alpha": np.zeros((1, 3, 3)),
    }
    base.update(arrays)
    np.savez(directory / "run.npz", **{k: v for k, v in base.items() if v is not None})


@pytest.mark.parametrize(
    ("arrays", "key"),
    [
        ({"alpha": None}, "alpha"),
        ({"x": np.full((2, 3, 1), np.nan)}, "x"),
        ({"x": np.zeros((2, 4, 1))}, "x"),
        ({"t": np.array([0.1, 0.0])}, "t"),
        ({"switch_times": np.array([0.2, 0.1]), "alpha": np.zeros((2, 3, 3))}, "switch_times"),
        ({"alpha": np.zeros((1, 2, 2))}, "alpha"),
    ],
)
def test_check_gains_bad_run_directories_exit_2(problem, tmp_path, capsys, arrays, key):
    bad = tmp_path / "bad"
    write_run(bad, **arrays)
    assert main(["check", "gains", str(problem), str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "run.npz" in err[0] and key in err[0] and "Traceback" not in err[0]


@pytest.mark.parametrize(
    ("extra", "key"),
    [
        ("[gains]\nmargin = 1.5\n", "gains.margin"),
        ('[gains]\nobjective = "quickest"\n', "gains.objective"),
        ("[gains]\ntheorem = 3\n", "gains.theorem"),
        ("[gains]\nlink_cap = -1.0\n", "gains.link_cap"),
        ("[gains]\nspeed = 1\n", "gains.speed"),
    ],
)
def test_synth_gains_bad_gains_table_exit_2(tmp_path, capsys, extra, key):
    path = tmp_path / "p.toml"
    path.write_text(EXAMPLE_1 + extra)
    assert main(["synth", "gains", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0]
    assert not (tmp_path / "o").exists()


def test_synth_gains_needs_single_integrators(tmp_path, capsys):
    path = tmp_path / "p.toml"
    path.write_text(
        EXAMPLE_1.replace(
            'preset = "single_integrator"', 'preset = "scalar_linear"\nparams = {a = 1.0}'
        )
    )
    assert main(["synth", "gains", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "agents[0]" in capsys.readouterr().err


def test_synth_gains_infeasible_lower_bounds_is_a_status(tmp_path, capsys):
    path = tmp_path / "p.toml"
    path.write_text(EXAMPLE_1 + "[gains]\nlink_lower = 10.0\n")
    assert main(["synth", "gains", str(path), "--horizon", "1", "--out", str(tmp_path / "o")]) == 1
    out = capsys.readouterr().out
    assert "gain_failed" in out and "agent 1" in out and "instant 0" in out
    info = json.loads((tmp_path / "o" / "run.json").read_text())
    assert info["status"] == "gain_failed"


@pytest.mark.parametrize(
    "argv",
    [
        ["synth", "gains", "f.toml", "--theorem", "3", "--out", "o"],
        ["synth", "gains", "f.toml", "--horizon", "-1", "--out", "o"],
        ["synth", "gains", "f.toml", "--objective", "nope", "--out", "o"],
        ["synth", "gains", "f.toml"],
        ["study", "nothing", "--out", "o"],
    ],
)
def test_usage_errors_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
