"""Reproducers: input a user can type never crashes, hangs or exhausts the machine.

Each case is a problem file (or flag) that once gave a traceback, an unbounded allocation or a
hang; each must now exit 2 with one line naming the file and the key, before any work.
"""

import json
import os
import time

import numpy as np
import pytest

from optcoord import limits
from optcoord.cli import main
from optcoord.errors import LimitError
from optcoord.io.examples import example_path

RING = "[network]\nmatrices = [[[1, 1, 0], [0, 1, 1], [1, 0, 1]]]\n"
AGENTS = '[[agents]]\npreset = "single_integrator"\ncount = 3\ninitial = [[0.5], [0.2], [0.3]]\n'


def custom_agent(f: str) -> str:
    return (
        RING + f'[[agents]]\nstate = ["x"]\ninput = ["u"]\nf = ["{f}"]\ng = [["1"]]\ncount = 3\n'
        "initial = [[0.5], [0.2], [0.3]]\n[cost]\nQ = 1.0\nR = 0.25\n"
    )


CASES = {
    "a 311-digit integer": (
        f"[network]\nmatrices = [[[{'9' * 311}]]]\n",
        "network.matrices[0][0][0]",
    ),
    "a 5000-digit integer (beyond int-to-str)": (
        f"[network]\nmatrices = [[[{'9' * 5000}]]]\n",
        "",
    ),
    "count = 2**64": (RING + AGENTS.replace("count = 3", "count = 18446744073709551616"), "count"),
    "count = 2**31": (RING + AGENTS.replace("count = 3", "count = 2147483648"), "agents[0].count"),
    "a superscript digit in a link key": (
        RING + AGENTS + '[cost]\nR = 0.25\n[cost.Q]\ndefault = 1.0\n"0,\u00b2" = 2.0\n',
        "cost.Q.0,\u00b2",
    ),
    "9,999 unary minus signs": (
        RING + f'[leader_signal]\nx0 = ["{"-" * 9999}t"]\n',
        "leader_signal.x0[0]",
    ),
    "a tower of powers": (custom_agent("((9**999)**999)**999"), "agents[0].f[0]"),
    "division by a constant zero": (custom_agent("x/0"), "agents[0].f[0]"),
    "an overflowing literal": (custom_agent("1e400*x"), "agents[0].f[0]"),
    "a constant that overflows": (custom_agent("exp(1000)*x"), "agents[0].f[0]"),
    "a non-real constant": (custom_agent("(-8)**(1/3)*x"), "agents[0].f[0]"),
    "a dwell time of 1e308 s (its sum overflowed)": (
        RING + "dwell = [1e308]\n",
        "network.dwell[0]",
    ),
    "a first instant of 1e300 s": (RING + "t0 = 1e300\n", "network.t0"),
}


def run(argv, capsys):
    status = main(argv)
    captured = capsys.readouterr()
    return status, captured.err.strip().splitlines()


@pytest.mark.parametrize("name", sorted(CASES))
def test_each_reproducer_exits_2_with_one_line(name, tmp_path, capsys):
    text, key = CASES[name]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    status, lines = run(["check", "completeness", str(path)], capsys)
    assert status == 2
    assert len(lines) == 1, lines
    assert str(path) in lines[0] and key in lines[0], lines[0]


def test_deeply_nested_json_is_refused(tmp_path, capsys):
    path = tmp_path / "deep.json"
    path.write_text('{"network": {"matrices": ' + "[" * 100_000 + "]" * 100_000 + "}}")
    status, lines = run(["check", "completeness", str(path)], capsys)
    assert status == 2 and len(lines) == 1
    assert "nested too deeply" in lines[0] and str(path) in lines[0]


def test_deeply_nested_toml_is_refused(tmp_path, capsys):
    path = tmp_path / "deep.toml"
    path.write_text("[network]\nmatrices = " + "[" * 50_000 + "]" * 50_000 + "\n")
    status, lines = run(["check", "completeness", str(path)], capsys)
    assert status == 2 and len(lines) == 1 and str(path) in lines[0]


def test_a_device_is_refused_unread(tmp_path, capsys, monkeypatch):
    """``/dev/zero`` (as a .toml name) reports size 0 and never ends: it is refused from its
    status, before it is opened for reading."""
    link = tmp_path / "zero.toml"
    os.symlink("/dev/zero", link)
    opened = []
    real_open = os.open
    monkeypatch.setattr(os, "open", lambda p, *a, **k: opened.append(p) or real_open(p, *a, **k))
    status, lines = run(["check", "completeness", str(link)], capsys)
    assert status == 2 and len(lines) == 1 and opened == []
    assert str(link) in lines[0] and "is a device, not a regular file" in lines[0]
    status, lines = run(["check", "completeness", "/dev/zero"], capsys)
    assert status == 2 and "expected a .toml or .json" in lines[0]


def test_file_size_is_checked_before_reading_and_the_flag_raises_it(tmp_path, capsys):
    path = tmp_path / "big.toml"
    path.write_text(RING + "# padding\n" * 2000)
    status, lines = run(["check", "completeness", str(path), "--limit", "file_bytes=1000"], capsys)
    assert status == 2 and "file_bytes = 1000" in lines[0] and "--limit file_bytes" in lines[0]
    status, _ = run(["check", "completeness", str(path), "--limit", "file_bytes=100000"], capsys)
    assert status == 0


def test_matrix_and_agent_counts_are_bounded_before_building(tmp_path, capsys):
    path = tmp_path / "edges.toml"
    path.write_text("[network]\nagents = 2000000\nedges = [[[0, 1]]]\n")
    status, lines = run(["check", "completeness", str(path)], capsys)
    assert status == 2 and "network.agents" in lines[0] and "limit agents" in lines[0]
    many = tmp_path / "many.toml"
    many.write_text("[network]\nmatrices = [" + ", ".join(["[[1]]"] * 12) + "]\n")
    status, lines = run(["check", "completeness", str(many), "--limit", "matrices=10"], capsys)
    assert status == 2 and "network.matrices" in lines[0] and "12" in lines[0]


def test_a_huge_periodic_window_is_reduced_before_work(tmp_path, capsys):
    path = tmp_path / "ring.toml"
    sequence_5 = example_path("report_sequence_5.toml").read_text()
    path.write_text(sequence_5.replace("[network]\n", "[network]\nwindow = 1000000000000000000\n"))
    began = time.process_time()
    assert main(["check", "completeness", str(path)]) == 0
    assert main(["check", "completeness", str(path), "--window", "1000000"]) == 0
    # not a timing assertion on the result: a guard that the work did not scale with W
    assert time.process_time() - began < 30
    assert "window(s) checked" in capsys.readouterr().out


def test_a_horizon_beyond_the_instant_limit_is_refused_before_simulating(tmp_path, capsys):
    path = tmp_path / "ring.toml"
    path.write_text(RING.replace("[network]\n", "[network]\nperiodic = true\n") + AGENTS)
    status, lines = run(
        ["synth", "gains", str(path), "--horizon", "1e9", "--out", str(tmp_path / "run")], capsys
    )
    assert status == 2 and len(lines) == 1
    assert "limit horizon = 1e+07" in lines[0] and "--limit horizon" in lines[0]
    raised = ["--limit", "horizon=1e10", "--out", str(tmp_path / "run")]
    status, lines = run(["synth", "gains", str(path), "--horizon", "1e9", *raised], capsys)
    assert status == 2 and len(lines) == 1
    assert "1e+09 is above the limit instants" in lines[0] and "--limit instants" in lines[0]
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("agents", "expected NAME=VALUE"),
        ("speed=3", "expected NAME=VALUE"),
        ("agents=lots", "expected a number"),
        ("agents=-1", "finite number > 0"),
        ("horizon=inf", "finite number > 0"),
    ],
)
def test_bad_limit_flags_are_refused(text, fragment, tmp_path, capsys):
    path = tmp_path / "ring.toml"
    path.write_text(RING)
    status, lines = run(["check", "completeness", str(path), "--limit", text], capsys)
    assert status == 2 and len(lines) == 1 and fragment in lines[0]


def test_limits_are_scoped_and_checked():
    assert limits.current() == limits.DEFAULTS
    raised = limits.DEFAULTS.replace(agents=5, horizon=2.5)
    assert (raised.agents, raised.horizon) == (5, 2.5)
    with limits.using(raised):
        limits.require("agents", 5, "agents")
        with pytest.raises(LimitError, match="6 is above the limit agents = 5"):
            limits.require("agents", 6, "agents")
    assert limits.current() == limits.DEFAULTS


NONFINITE = custom_agent("-x + 1e-90*exp(1000*x)")  # finite at 0, inf at the sample states


@pytest.mark.parametrize(("method", "where"), [("model", "sample state 0"), ("data", "t = 0 s")])
def test_a_run_time_overflow_is_a_status_naming_agent_and_time(method, where, tmp_path, capsys):
    path = tmp_path / "steep.toml"
    path.write_text(NONFINITE)
    status = main(["pi", str(path), "--method", method, "--out", str(tmp_path / method)])
    out = capsys.readouterr().out
    assert status == 1
    assert out.startswith("NON_FINITE: non-finite values: agent 0, iteration 1, ")
    assert where in out.splitlines()[0]


def test_a_non_finite_linearisation_is_not_admissible_with_the_agent(tmp_path, capsys):
    path = tmp_path / "nan.toml"
    path.write_text(custom_agent("-x + x*1e90*1e90*1e90*1e90*x"))  # 0 * inf at the origin
    assert main(["pi", str(path), "--out", str(tmp_path / "out")]) == 1
    out = capsys.readouterr().out
    assert out.startswith("NOT_ADMISSIBLE: ") and "not finite at the equilibrium" in out
    assert "agent 0, state 0" in out


def test_a_large_network_by_edges_never_allocates_n_by_n(tmp_path, capsys):
    """The edges form once requested 74.5 GiB for a dense delay matrix at 10^5 agents.  A
    ring of 30,000 agents (a dense delay matrix: 7.2 GB) now loads and is checked within 256 MiB
    of Python allocations (tracemalloc; benchmarks/large_network.py runs 10^5); policy
    iteration, which is dense by nature, refuses it with the limit that says so."""
    import tracemalloc

    n = 30_000
    ring = ", ".join(f"[{i}, {(i + 1) % n}]" for i in range(n))
    path = tmp_path / "ring.toml"
    path.write_text(
        f"[network]\nagents = {n}\ndelay = 0.05\nedges = [[{ring}]]\n"
        f'[[agents]]\npreset = "single_integrator"\ncount = {n}\n'
    )
    tracemalloc.start()
    try:
        assert main(["check", "completeness", str(path)]) == 0
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 256 << 20, f"peak {peak / 2**20:.0f} MiB"
    assert "has a spanning tree" in capsys.readouterr().out
    status, lines = run(["pi", str(path), "--out", str(tmp_path / "run")], capsys)
    assert status == 2 and "limit dense_agents = 10000" in lines[0]


def test_gain_synthesis_and_its_checks_on_12000_agents_stay_sparse(tmp_path, capsys):
    """Above the dense_agents limit (one N x N float array: 1.15 GB), `synth gains` and
    `check gains` run on the links: within 160 MiB of Python allocations, with every verdict
    holding.  The ring 0 -> 1 -> ... -> N-1 -> 0 (agent l listens to l + 1) starts sorted, so
    the contraction is that of the two ends, and the run has few events."""
    import tracemalloc

    n = 12_000
    ring = ", ".join(f"[{i}, {(i + 1) % n}]" for i in range(n))
    start = ", ".join(f"[{i / n}]" for i in range(n))
    path = tmp_path / "ring.toml"
    path.write_text(
        f"[network]\nagents = {n}\ndwell = 0.1\nperiodic = true\nedges = [[{ring}]]\n"
        f'[[agents]]\npreset = "single_integrator"\ncount = {n}\ninitial = [{start}]\n'
        "[gains]\nhorizon = 0.25\n"
    )
    out = tmp_path / "run"
    tracemalloc.start()
    try:
        assert main(["synth", "gains", str(path), "--out", str(out)]) == 0
        capsys.readouterr()
        assert main(["check", "gains", str(path), str(out), "--json"]) == 0
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 160 << 20, f"peak {peak / 2**20:.0f} MiB"
    verdicts = json.loads(capsys.readouterr().out)
    assert verdicts["consistency"]["witness"]["instants"] == 3
    assert verdicts["gain_conditions"]["witness"]["agents"] == n
    with np.load(out / "run.npz") as arrays:
        assert "alpha" not in arrays.files and arrays["alpha_values"].size == 3 * n


# --- numbers past the float range or the sign a seed can take --------------------------------

NETWORK = """
[network]
matrices = [[[1, 0], [1, 1]]]
dwell = 0.1
periodic = true

[[agents]]
preset = "single_integrator"
count = 2
initial = [[0.0], [1.0]]

[cost]
Q = 1.0
R = 1.0
"""


def exit_code(args):
    """main's exit status, whether it returns it or the parser exits with it."""
    try:
        return main(args)
    except SystemExit as stop:
        return stop.code


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["synth", "gains", "{file}", "--horizon", "1e308", "--out", "{out}"], "horizon"),
        (["record", "{file}", "--dt", "5e-324", "--out", "{out}.npz"], "state values"),
        (["record", "{file}", "--seed", "-1", "--out", "{out}.npz"], "--seed"),
    ],
)
def test_numbers_out_of_range_exit_2_with_one_line(argv, fragment, tmp_path, capsys):
    path = tmp_path / "net.toml"
    path.write_text(NETWORK)
    out = tmp_path / "out"
    code = exit_code([a.format(file=path, out=out) for a in argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and fragment in err[0], err
    assert not any(p.name.startswith("out") for p in tmp_path.iterdir())


def test_a_negative_draw_seed_is_refused_by_the_parser(tmp_path, capsys):
    from optcoord.io.examples import example_path

    campaign = str(example_path("campaign_small.toml"))
    code = exit_code(["draw", campaign, "--seed", "-5", "--out", str(tmp_path / "s.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "integer >= 0, got -5" in err[0]
    assert not (tmp_path / "s.json").exists()


def test_a_misspelt_limit_is_named_with_the_closest_name(tmp_path, capsys):
    path = tmp_path / "p.toml"
    path.write_text("[network]\nmatrices = [[[1]]]\n")
    status, lines = run(["check", "completeness", str(path), "--limit", "agnts=5"], capsys)
    assert status == 2 and "did you mean 'agents'?" in lines[0] and len(lines) == 1
    status, lines = run(["check", "completeness", str(path), "--limit", "zzz=5"], capsys)
    assert status == 2 and "did you mean" not in lines[0]
