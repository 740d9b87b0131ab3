import json
import tomllib

import numpy as np
import pytest

from optcoord.cli import main
from optcoord.io.examples import example_path

EXAMPLE_1 = example_path("report_sequence_5.toml").read_text()
"""Report Example 1: sequence (5), dwell 0.1 s, three single integrators."""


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
        t, x, tk = run["t"], run["x"], run["switch_times"]
        links, values, index = run["alpha_links"], run["alpha_values"], run["matrix_index"]
    assert x.shape == (t.size, 3, 1) and tk.size == 100 and index.shape == (100,)
    # the sparse gains: (k, l, j) rows, each a link of S(t_k) of Example 1 (so l != j)
    assert links.shape == (values.size, 3) and np.issubdtype(links.dtype, np.integer)
    mats = [np.array(m) for m in tomllib.loads(EXAMPLE_1)["network"]["matrices"]]
    k, l, j = links.T
    assert np.all(np.array([mats[i][a, b] for i, a, b in zip(index[k], l, j, strict=True)]) == 1)
    assert np.all(l != j) and np.all(values >= 0) and set(k) == set(range(100))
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
    arrays["alpha_values"][arrays["alpha_links"][:, 0] == 5] *= 50.0  # far above the bound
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


# --- a run is re-derived, not trusted: one test per tamper class -----------------


@pytest.fixture
def genuine(problem, tmp_path):
    out = tmp_path / "genuine"
    assert main(["synth", "gains", str(problem), "--horizon", "3", "--out", str(out)]) == 0
    with np.load(out / "run.npz") as run:
        arrays = dict(run)
    return out, arrays


def _rewrite(directory, arrays, info=None):
    np.savez(directory / "run.npz", **arrays)
    if info is not None:
        (directory / "run.json").write_text(json.dumps(info))


def _check(problem, directory, capsys, *extra):
    capsys.readouterr()
    status = main(["check", "gains", str(problem), str(directory), "--json", *extra])
    out, err = capsys.readouterr()
    return status, (json.loads(out) if out else None), err


def test_the_untampered_run_is_consistent(problem, genuine, capsys):
    status, verdicts, _ = _check(problem, genuine[0], capsys)
    assert status == 0 and verdicts["consistency"]["holds"]
    assert verdicts["consistency"]["witness"]["instants"] == 30


def test_zero_gains_with_a_made_up_decaying_trajectory_are_refused(problem, genuine, capsys):
    out, arrays = genuine
    arrays["alpha_values"] = np.zeros_like(arrays["alpha_values"])
    x0 = arrays["x"][0]
    arrays["x"] = x0[None] * np.exp(-arrays["t"])[:, None, None] + 0.05 * (
        1 - np.exp(-arrays["t"])[:, None, None]
    )
    _rewrite(out, arrays)
    status, verdicts, _ = _check(problem, out, capsys)
    assert status == 1 and not verdicts["holds"]
    c = verdicts["consistency"]["counterexample"]
    assert c["first_failure"] == "solution" and c["allowed"] == [0.0, 0.0]
    # the inequalities alone cannot see it: zero gains satisfy (13)-(15) wherever states differ
    assert verdicts["gain_conditions"]["holds"] is True


def test_halved_gains_are_refused(problem, genuine, capsys):
    out, arrays = genuine
    arrays["alpha_values"] = arrays["alpha_values"] / 2
    _rewrite(out, arrays)
    status, verdicts, _ = _check(problem, out, capsys)
    assert status == 1
    c = verdicts["consistency"]["counterexample"]
    assert c["first_failure"] == "solution" and c["instant"] == 0
    assert c["velocity"] == pytest.approx(2 * c["allowed"][1], rel=1e-9)
    assert verdicts["gain_conditions"]["holds"]  # halved gains still satisfy (13)-(15)


def test_shifted_instants_and_a_changed_start_are_refused(problem, genuine, capsys):
    out, arrays = genuine
    shifted = dict(arrays, switch_times=arrays["switch_times"] + 0.01)
    _rewrite(out, shifted)
    status, verdicts, _ = _check(problem, out, capsys)
    assert status == 1 and verdicts["consistency"]["counterexample"]["first_failure"] == "schedule"
    moved = dict(arrays)
    moved["x"] = arrays["x"].copy()
    moved["x"][:, 2] += 0.5  # the same motion from another start
    _rewrite(out, moved)
    status, verdicts, _ = _check(problem, out, capsys)
    assert status == 1
    c = verdicts["consistency"]["counterexample"]
    assert (c["first_failure"], c["first_agent"]) == ("initial", 2)


def test_a_decimated_trajectory_is_refused(problem, genuine, capsys):
    out, arrays = genuine
    keep = np.r_[0 : arrays["t"].size : 2]  # every other sample: segments span two intervals
    _rewrite(out, dict(arrays, t=arrays["t"][keep], x=arrays["x"][keep]))
    status, verdicts, _ = _check(problem, out, capsys)
    assert status == 1
    c = verdicts["consistency"]["counterexample"]
    # the first merged segment, [0, 0.2], has one velocity where the law changes at t = 0.1
    assert c["first_failure"] == "solution" and c["first_time"] == pytest.approx(0.1)


THEOREM_VALUES = [(3, "3"), (2.7, "2.7"), (True, "True"), ("1", "'1'")]


@pytest.mark.parametrize(("value", "shown"), THEOREM_VALUES)
def test_an_unknown_theorem_in_run_json_is_unusable(problem, genuine, capsys, value, shown):
    out = genuine[0]
    info = json.loads((out / "run.json").read_text())
    info["theorem"] = value
    (out / "run.json").write_text(json.dumps(info))
    status, verdicts, err = _check(problem, out, capsys)
    assert status == 2 and verdicts is None
    line = err.strip()
    assert "run.json" in line and "theorem" in line and shown in line and "\n" not in line


@pytest.mark.parametrize(
    ("change", "key", "fragment"),
    [
        (lambda a: dict(a, t=a["t"][:1], x=a["x"][:1]), "t", "at least two"),
        (lambda a: dict(a, x=a["x"] * (1 + 0j)), "x", "complex"),
        (
            lambda a: dict(a, alpha_values=a["alpha_values"].astype(object)),
            "alpha_values",
            "pickles",
        ),
        (lambda a: dict(a, bonus=np.ones(3)), "bonus", "unknown array"),
        (lambda a: dict(a, matrix_index=a["matrix_index"] * (1 + 0j)), "matrix_index", "complex"),
        (lambda a: dict(a, matrix_index=a["matrix_index"][:-1]), "matrix_index", "shape"),
    ],
)
def test_truncated_complex_and_pickled_arrays_are_unusable(
    problem, genuine, capsys, change, key, fragment
):
    out, arrays = genuine
    _rewrite(out, change(arrays))
    status, _, err = _check(problem, out, capsys)
    assert status == 2
    line = err.strip()
    assert "run.npz" in line and key in line and fragment in line and "Traceback" not in err


def test_an_oversized_archive_is_refused_unread(problem, genuine, capsys, monkeypatch):
    from optcoord.io import npz

    out, arrays = genuine
    np.savez_compressed(out / "run.npz", **arrays, matrices=np.zeros(4 << 20))  # 32 MiB of zeros
    assert (out / "run.npz").stat().st_size < 1 << 20  # the archive itself is small
    read = []
    monkeypatch.setattr(npz, "_read_member", lambda *a, **k: read.append(a))
    status, _, err = _check(problem, out, capsys, "--limit", "record_bytes=16e6")
    assert status == 2 and read == []  # refused from the archive's directory, not unpacked
    assert "run.npz" in err and "record_bytes" in err and "refused unread" in err


def test_the_dense_form_of_the_gains_gives_the_same_verdicts(problem, genuine, capsys):
    """A producer may write `alpha` (K, N, N) instead of the sparse pair: same run, same
    verdicts, to the digit."""
    out, arrays = genuine
    status, sparse_verdicts, _ = _check(problem, out, capsys)
    dense = np.zeros((arrays["switch_times"].size, 3, 3))
    k, l, j = arrays["alpha_links"].T
    dense[k, l, j] = arrays["alpha_values"]
    plain = {key: v for key, v in arrays.items() if not key.startswith("alpha_")}
    _rewrite(out, dict(plain, alpha=dense))
    status_dense, dense_verdicts, _ = _check(problem, out, capsys)
    assert status == status_dense == 0 and dense_verdicts == sparse_verdicts


@pytest.mark.parametrize(
    ("change", "key", "fragment"),
    [
        (lambda a: dict(a, alpha=np.zeros((30, 3, 3))), "alpha", "give the gains once"),
        (lambda a: {k: v for k, v in a.items() if k != "alpha_values"}, "alpha_values", "missing"),
        (lambda a: dict(a, alpha_links=a["alpha_links"].astype(float)), "alpha_links", "integers"),
        (lambda a: dict(a, alpha_values=a["alpha_values"][1:]), "alpha_values", "expected shape"),
        (
            lambda a: dict(a, alpha_links=np.vstack([a["alpha_links"][:-1], [[30, 0, 1]]])),
            "alpha_links",
            "instant below 30",
        ),
        (
            lambda a: dict(a, alpha_links=np.vstack([a["alpha_links"][:-1], [[0, 3, 1]]])),
            "alpha_links",
            "agents below 3",
        ),
        (
            lambda a: dict(a, alpha_links=np.vstack([a["alpha_links"][:-1], a["alpha_links"][:1]])),
            "alpha_links",
            "appear once",
        ),
    ],
)
def test_malformed_sparse_gains_are_unusable(problem, genuine, capsys, change, key, fragment):
    out, arrays = genuine
    _rewrite(out, change(arrays))
    status, _, err = _check(problem, out, capsys)
    line = err.strip()
    assert status == 2 and "run.npz" in line and key in line and fragment in line, line
    assert "\n" not in line


def test_the_documented_snippet_rebuilds_the_dense_gains(genuine, monkeypatch):
    """docs/run-directory.md shows how to get the dense gains of a small run: it works, and
    gives what `check gains` reads."""
    import re
    from pathlib import Path

    from optcoord.io.run_directory import read_run

    doc = (Path(__file__).parents[1] / "docs" / "run-directory.md").read_text()
    (snippet,) = re.findall(r"```python\n(.*?)```", doc, re.S)
    out, _ = genuine
    monkeypatch.chdir(out.parent)
    out.rename(out.parent / "run")
    scope: dict = {}
    exec(snippet, scope)
    data = read_run(out.parent / "run", 3)
    assert scope["alpha"].shape == (30, 3, 3)
    np.testing.assert_array_equal(scope["alpha"], np.asarray([a.toarray() for a in data.alpha]))


# --- Theorem 1 assumes no delays ------------------------------------------------------------

DELAYED = EXAMPLE_1.replace("periodic = true", "periodic = true\ndelay = 0.05")


def test_theorem_1_on_a_network_with_delays_is_refused_with_one_line(tmp_path, capsys):
    path = tmp_path / "delayed.toml"
    path.write_text(DELAYED)
    out = tmp_path / "run"
    code = main(
        ["synth", "gains", str(path), "--theorem", "1", "--horizon", "1", "--out", str(out)]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and not out.exists()
    assert len(err) == 1 and "delayed.toml" in err[0] and "--theorem" in err[0]
    assert "delays up to 0.05 s; Theorem 1 assumes none: use --theorem 2" in err[0]
    path.write_text(DELAYED + "\n[gains]\ntheorem = 1\n")
    assert main(["synth", "gains", str(path), "--horizon", "1", "--out", str(out)]) == 2
    assert "gains.theorem" in capsys.readouterr().err


def test_a_network_with_delays_defaults_to_theorem_2_and_its_margins_agree(tmp_path, capsys):
    path = tmp_path / "delayed.toml"
    path.write_text(DELAYED)
    out = tmp_path / "run"
    assert main(["synth", "gains", str(path), "--horizon", "3", "--out", str(out)]) == 0
    info = json.loads((out / "run.json").read_text())
    assert info["theorem"] == 2 and info["gain_conditions"]["holds"]
    assert info["gain_conditions"]["condition"] == "Theorem 2 gain conditions"
    capsys.readouterr()
    assert main(["check", "gains", str(path), str(out), "--theorem", "1"]) == 2
    assert "Theorem 1 assumes none" in capsys.readouterr().err
