"""Campaigns on Dask: a small campaign on a 2-worker LocalCluster, a worker killed
mid-run, resuming, a separately started scheduler and worker, bad campaign files, and the
statistics of the summary against references written here."""

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.dataset as ds
import pytest
from dask.distributed import Client, LocalCluster

from optcoord.campaign.engine import run_campaign
from optcoord.campaign.rows import COLUMNS, read_results, schema
from optcoord.campaign.spec import MAX_LABEL, campaign_from_dict
from optcoord.campaign.summary import wilson_interval
from optcoord.campaign.tasks import run_task
from optcoord.cli import main
from optcoord.errors import SpecError
from optcoord.io.examples import example_path

SMALL = {
    "campaign": {"seeds": 6},
    "generator": {
        "family": "ring_chords",
        "agents": 4,
        "p": 0.2,
        "matrices": 2,
        "dwell": [0.1, 0.2],
        "delay": [0.0, 0.0],
        "horizon": 4.0,
    },
    "methods": [
        {"job": "check_completeness"},
        {"job": "synth_gains", "objective": "standard"},
        {"job": "synth_gains", "theorem": 1, "objective": "report"},
    ],
}


def campaign(**changes):
    data = json.loads(json.dumps(SMALL))
    data["campaign"].update(changes)
    return campaign_from_dict(data, source="small.toml")


def rows_of(folder):
    table = read_results(folder).to_pylist()
    return {r["key"]: r for r in table}, len(table)


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",
    ) as c:
        yield c


def test_a_campaign_on_two_workers_equals_the_same_tasks_in_process(cluster, tmp_path):
    """Every task once; each row equal (but for its seconds) to running the pure task alone."""
    c = campaign()
    outcome = run_campaign(c, tmp_path / "out", scheduler=cluster.scheduler_address)
    assert (outcome.total, outcome.ran, outcome.skipped, outcome.errors) == (18, 18, 0, 0)
    rows, count = rows_of(tmp_path / "out")
    assert count == len(rows) == 18
    whole = ds.dataset(tmp_path / "out" / "results", format="parquet").to_table()
    assert whole.num_rows == 18 and "verdicts" in whole.column_names
    for seed in (0, 5):
        alone = run_task(c, 2, seed)
        row = rows[alone["key"]]
        for k, v in alone.items():
            if k != "seconds":
                assert row[k] == v or (
                    isinstance(v, float) and math.isnan(v) and math.isnan(row[k])
                ), k
    assert {r["method"] for r in rows.values()} == {m.label for m in c.methods}
    assert all(r["holds"] for r in rows.values() if r["job"] == "check_completeness")


def test_a_worker_killed_mid_run_loses_and_duplicates_nothing(cluster, tmp_path):
    c = campaign(seeds=10)
    with Client(cluster) as client:
        pids = list(client.run(os.getpid).values())
    killed = []

    def kill_one(row):
        if not killed:
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])

    outcome = run_campaign(
        c, tmp_path / "out", scheduler=cluster.scheduler_address, on_row=kill_one
    )
    assert killed and outcome.ran == 30
    rows, count = rows_of(tmp_path / "out")
    assert count == len(rows) == 30  # every key exactly once
    assert all(r["status"] != "error" for r in rows.values()), [
        r["message"] for r in rows.values() if r["status"] == "error"
    ]


def test_an_interrupted_campaign_keeps_its_rows_and_resumes(tmp_path):
    c = campaign()
    seen = []

    def stop_after_four(row):
        seen.append(row["key"])
        if len(seen) == 4:
            raise KeyboardInterrupt

    first = run_campaign(c, tmp_path / "out", scheduler="synchronous", on_row=stop_after_four)
    assert first.interrupted and first.ran == 4
    rows, count = rows_of(tmp_path / "out")
    assert count == 4 and set(rows) == set(seen)
    again = run_campaign(c, tmp_path / "out", scheduler="synchronous")
    assert (again.skipped, again.ran, again.interrupted) == (4, 14, False)
    rows, count = rows_of(tmp_path / "out")
    assert count == len(rows) == 18


def test_the_cli_resumes_and_refuses_another_campaign_in_the_folder(tmp_path, capsys):
    path = tmp_path / "c.json"
    path.write_text(json.dumps(SMALL))
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--out", str(out), "--workers", "2"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["rows"] == 18 and (out / "summary.html").is_file()
    assert main(["campaign", str(path), "--out", str(out), "--workers", "1"]) == 0
    assert "18 already done (skipped), 0 run now" in capsys.readouterr().out
    other = json.loads(json.dumps(SMALL))
    other["campaign"]["seeds"] = 7
    path.write_text(json.dumps(other))
    assert main(["campaign", str(path), "--out", str(out)]) == 2
    assert "another campaign" in capsys.readouterr().err


def _dask(*argv, **options):
    """The ``dask`` command of this environment (``dask scheduler``, ``dask worker``), as a user
    starts a cluster on their machines."""
    exe = Path(sys.executable).with_name("dask")
    command = [str(exe)] if exe.exists() else [sys.executable, "-m", "dask"]
    return subprocess.Popen([*command, *argv], stderr=subprocess.DEVNULL, **options)


def _free_port():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("how", ["address", "scheduler file"])
def test_a_cluster_the_user_started_runs_the_campaign(tmp_path, capsys, how):
    """``dask scheduler`` and ``dask worker`` processes on 127.0.0.1, started as a user starts
    them; the campaign reaches them by address or by scheduler file, and its Parquet results
    read the same with pyarrow, pandas and DuckDB."""
    port = _free_port()
    file = tmp_path / "scheduler.json"
    address = f"tcp://127.0.0.1:{port}"
    where = ["--scheduler-file", str(file)] if how == "scheduler file" else []
    scheduler = _dask(
        "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard", *where
    )
    worker = None
    try:
        target = str(file) if how == "scheduler file" else address
        worker = _dask(
            "worker", *(["--scheduler-file", str(file)] if how == "scheduler file" else [address]),
            "--host", "127.0.0.1", "--nworkers", "2", "--nthreads", "1", "--no-dashboard",
        )  # fmt: skip
        if how == "scheduler file":
            deadline = time.monotonic() + 60
            while not file.exists() and time.monotonic() < deadline:
                time.sleep(0.2)
        path = tmp_path / "c.json"
        path.write_text(json.dumps(SMALL))
        out = tmp_path / "out"
        assert main(["campaign", str(path), "--out", str(out), "--scheduler", target]) == 0
        rows, count = rows_of(out)
        assert count == len(rows) == 18
        _assert_three_readers_agree(out)
    finally:
        for p in (worker, scheduler):
            if p is not None:
                p.terminate()
                p.wait(timeout=30)


def _assert_three_readers_agree(out):
    import duckdb
    import pandas as pd

    arrow = read_results(out).sort_by("key")
    frame = pd.read_parquet(out / "results").sort_values("key").reset_index(drop=True)
    glob = str(out / "results" / "*.parquet")
    duck = duckdb.sql(f"SELECT key, seed, method, holds, spread_final FROM '{glob}' ORDER BY key")
    rows = duck.fetchall()
    assert [r[0] for r in rows] == arrow.column("key").to_pylist() == frame["key"].tolist()
    assert [r[1] for r in rows] == arrow.column("seed").to_pylist() == frame["seed"].tolist()
    assert [r[3] for r in rows] == arrow.column("holds").to_pylist() == frame["holds"].tolist()
    spreads = arrow.column("spread_final").to_pylist()
    assert np.array_equal(np.array([r[4] for r in rows], float), np.array(spreads, float), True)
    assert np.array_equal(frame["spread_final"].to_numpy(float), np.array(spreads, float), True)
    assert list(frame.columns) == list(arrow.column_names)


def test_draw_writes_the_problem_that_reproduces_a_row(tmp_path):
    path = tmp_path / "c.json"
    path.write_text(json.dumps(SMALL))
    c = campaign_from_dict(SMALL, source=str(path))
    row = run_task(c, 2, 3)
    problem = tmp_path / "seed3.json"
    assert main(["draw", str(path), "--seed", "3", "--out", str(problem)]) == 0
    run_dir = tmp_path / "run"
    main(f"synth gains {problem} --theorem 1 --objective report --out {run_dir}".split())
    info = json.loads((run_dir / "run.json").read_text())
    assert np.max(info["spread_final"]) == pytest.approx(row["spread_final"], rel=1e-12, abs=1e-15)
    assert main(["draw", str(path), "--seed", "3", "--out", str(problem)]) == 2


def test_the_example_campaign_file_is_valid():
    from optcoord.campaign.spec import load_campaign

    c = load_campaign(example_path("campaign_small.toml"))
    assert c.seeds == 20 and c.methods[0].job == "check_completeness"


@pytest.mark.parametrize(
    ("change", "key", "expected"),
    [
        ({"campaign": {}}, "campaign.seeds", "missing"),
        ({"campaign": {"seeds": 0}}, "campaign.seeds", ">= 1"),
        ({"generator": {"family": "tree"}}, "generator.family", "erdos_renyi"),
        ({"generator": {"p": 1.5}}, "generator.p", "probability"),
        ({"generator": {"dwell": [0.3, 0.1]}}, "generator.dwell", "low <= high"),
        ({"generator": {"agents": 1}}, "generator.agents", ">= 2"),
        ({"generator": {"colour": 1}}, "generator.colour", "unknown key"),
        ({"generator": {"family": "ring_chord"}}, "generator.family", "did you mean 'ring_chords'"),
        ({"methods": []}, "methods", "one or more"),
        ({"methods": [{"job": "fly"}]}, "methods[0].job", "expected one of"),
        ({"methods": [{"job": "synth_gains", "theorem": 3}]}, "methods[0].theorem", "1 or 2"),
        (
            {"methods": [{"job": "synth_gains", "basis": "quadratic"}]},
            "methods[0].basis",
            "not a setting",
        ),
        ({"methods": [{"job": "pi"}]}, "methods[0].job", "one fixed matrix"),
        (
            {"methods": [{"job": "check_completeness"}, {"job": "check_completeness"}]},
            "methods",
            "same label",
        ),
    ],
)
def test_bad_campaign_files_exit_2_naming_the_key(tmp_path, capsys, change, key, expected):
    data = json.loads(json.dumps(SMALL))
    for table, value in change.items():
        if table == "methods":
            data["methods"] = value
        elif value:
            data[table].update(value)
        else:
            data[table] = {}
    path = tmp_path / "c.json"
    path.write_text(json.dumps(data))
    assert main(["campaign", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err and expected in err, err


@pytest.mark.parametrize(("k", "n"), [(0, 10), (3, 10), (10, 10), (17, 200)])
def test_the_wilson_interval_solves_its_defining_quadratic(k, n):
    """The interval's ends are the p with (k/n - p)^2 = z^2 p (1 - p) / n (the score test at
    the 95% level), solved here as a quadratic in p."""
    z = 1.959963984540054
    ph = k / n
    a, b, c = 1 + z * z / n, -(2 * ph + z * z / n), ph * ph
    roots = sorted(np.roots([a, b, c]).real)
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(max(roots[0], 0.0), abs=1e-12)
    assert hi == pytest.approx(min(roots[1], 1.0), abs=1e-12)


def test_a_base_problem_keeps_its_agents_and_redraws_their_initial_states(tmp_path):
    from optcoord.campaign.generator import draw_problem
    from optcoord.io.problem_file import problem_from_dict

    base = tmp_path / "base.toml"
    base.write_text(
        "[network]\nmatrices = [[[1, 1, 0], [0, 1, 1], [1, 0, 1]]]\n"
        '[[agents]]\npreset = "single_integrator"\ncount = 2\ninitial = [[0.0], [0.0]]\n'
        '[[agents]]\npreset = "scalar_linear"\nparams = {a = -1.0}\ninitial = [0.0]\n'
    )
    data = {
        "campaign": {"seeds": 2, "problem": "base.toml", "initial": [2.0, 3.0]},
        "methods": [{"job": "check_completeness"}],
    }
    c = campaign_from_dict(data, source=str(tmp_path / "c.toml"), base=tmp_path)
    first, second = (problem_from_dict(draw_problem(c, s)[0]) for s in (0, 1))
    assert [a.name for a in first.agents] == ["single_integrator"] * 2 + ["scalar_linear"]
    assert first.agents[2].params == {"a": -1.0}
    assert np.all((first.initial >= 2.0) & (first.initial <= 3.0))
    assert not np.array_equal(first.initial, second.initial)
    np.testing.assert_array_equal(first.initial, problem_from_dict(draw_problem(c, 0)[0]).initial)


# --- the summary never crashes, and keeps the four kinds of answer apart ---------------------


def theorem_only(seeds):
    data = json.loads(json.dumps(SMALL))
    data["campaign"]["seeds"] = seeds
    data["methods"] = [{"job": "synth_gains", "theorem": 1, "objective": "report"}]
    return campaign_from_dict(data, source="theorem-only.toml")


def test_a_campaign_of_only_theorem_methods_writes_its_summary(tmp_path):
    from optcoord.campaign.summary import write_summary

    c = theorem_only(3)
    run_campaign(c, tmp_path / "out", scheduler="synchronous")
    table = read_results(tmp_path / "out")
    rows = table.to_pylist()
    assert len(rows) == 3
    for row in rows:  # the four kinds of answer are columns, and margin agrees with hypotheses
        assert row["trusted"] and row["hypotheses"] and row["margin"] >= 0
    write_summary(c, table, tmp_path / "out")
    answers = json.loads((tmp_path / "out" / "summary.json").read_text())["methods"][0]["answers"]
    assert answers["trusted"] == 3 and answers["untrusted"] == 0 == answers["errors"]
    assert answers["hypotheses_violated"] == 0
    page = (tmp_path / "out" / "summary.html").read_text()
    assert "runs not trusted" in page and "proof points" in page
    # equal margins everywhere (the histogram once raised "Too many bins"), one seed, all
    # errors, no rows at all: each writes a summary
    equal = table.set_column(
        table.schema.get_field_index("margin"), "margin", pa.array([0.25] * 3, pa.float64())
    )
    for case, t in {
        "equal": equal,
        "one": table.slice(0, 1),
        "errors": table.set_column(
            table.schema.get_field_index("status"), "status", pa.array(["error"] * 3)
        ),
        "empty": table.slice(0, 0),
    }.items():
        out = tmp_path / case
        out.mkdir()
        data = write_summary(c, t, out)
        assert (out / "summary.html").stat().st_size > 0, case
        assert json.loads((out / "summary.json").read_text()) == data
    assert data["methods"][0]["failure"]["ci95"] is None  # no rows: no interval, not NaN


def test_an_untrusted_run_is_never_counted_as_a_theorem_failure():
    from optcoord.campaign.summary import _answers

    get = {
        "trusted": np.array([True, False, True, True]),
        "hypotheses": np.array([True, True, False, True]),
        "reached": np.array([True, False, True, False]),
        "proof_points": np.array([True, False, True, False]),
        "proof_genuine_failure": np.array([False, True, False, True]),
        "spread_final": np.array([0.0, 1.0, 0.0, 1e-3]),
        "spread_half": np.array([0.0, 1.0, 0.0, 1e-2]),
    }
    got = _answers(get, np.array(["completed"] * 4))
    assert got == {
        "errors": 0,
        "untrusted": 1,
        "trusted": 3,
        "hypotheses_violated": 1,
        "not_reached": 1,
        "not_reached_still_contracting": 1,
        "not_reached_stalled": 0,
        "proof_points_failed": 1,
        "proof_step_fails_for_a_genuine_solution": 1,  # the untrusted run's is not counted
    }


# --- nothing served or written where it should not be ---------------------------------------


LISTENING = """
import json, psutil
from optcoord.campaign.engine import connect
with connect(None, 2) as client:
    me = psutil.Process()
    found = [c.laddr.ip for p in [me, *me.children(recursive=True)]
             for c in p.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN]
    profiling = client.run(lambda dask_worker: "profile" in dask_worker.periodic_callbacks)
    print(json.dumps({"link": client.dashboard_link, "listening": found,
                      "profiling": list(profiling.values())}))  # fmt: skip
"""


def test_a_local_cluster_listens_on_loopback_only_and_does_not_profile_its_tasks():
    # in a process of its own: the suite's other clusters must not be counted
    done = subprocess.run(
        [sys.executable, "-c", LISTENING], capture_output=True, text=True, check=True, timeout=120
    )
    seen = json.loads(done.stdout.strip().splitlines()[-1])
    assert "127.0.0.1" in seen["link"]
    assert len(seen["listening"]) >= 3  # the scheduler, the dashboard, the workers
    assert set(seen["listening"]) <= {"127.0.0.1", "::1"}, seen["listening"]
    assert seen["profiling"] == [False, False]  # no statistical profiler in either worker


def test_draw_never_writes_through_a_file_planted_at_a_temporary_name(tmp_path):
    path = tmp_path / "c.json"
    path.write_text(json.dumps(SMALL))
    victim = tmp_path / "victim"
    (tmp_path / ".seed3.json.tmp").symlink_to(victim)  # the name draw once wrote first
    problem = tmp_path / "seed3.json"
    assert main(["draw", str(path), "--seed", "3", "--out", str(problem)]) == 0
    assert not victim.exists() and json.loads(problem.read_text())["network"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [".seed3.json.tmp", "c.json", "seed3.json"]


def test_an_output_lock_planted_as_a_symlink_is_refused_and_nothing_is_created(tmp_path, capsys):
    path = tmp_path / "c.json"
    path.write_text(json.dumps(SMALL))
    problem = tmp_path / "seed3.json"
    assert main(["draw", str(path), "--seed", "3", "--out", str(problem)]) == 0
    victim = tmp_path / "victim"
    (tmp_path / ".run.optcoord-lock").symlink_to(victim)
    capsys.readouterr()
    code = main(["synth", "gains", str(problem), "--horizon", "1", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "run" in err[0]
    assert not victim.exists() and not (tmp_path / "run").exists()


def test_reproduce_commands_are_quoted_for_the_shell(tmp_path):
    import shlex

    from optcoord.campaign.summary import _commands

    source = "c;$(touch PWNED) `touch PWNED2`.toml"
    c = campaign_from_dict(SMALL, source=source)
    for method in c.methods:
        for command in _commands(c, method, 3):
            assert source in shlex.split(command)[2:3] or source not in command
            harmless = command.replace("optcoord", "true", 1)
            subprocess.run(["sh", "-c", harmless], cwd=tmp_path, check=True)
    assert not (tmp_path / "PWNED").exists() and not (tmp_path / "PWNED2").exists()


@pytest.mark.parametrize("label", ["$x^$", "a $\\frac{ label", "x" * MAX_LABEL])
def test_a_method_label_is_drawn_as_plain_short_text(tmp_path, label):
    from optcoord.campaign.summary import write_summary
    from optcoord.campaign.summary_page import _legend_label

    data = json.loads(json.dumps(SMALL))
    data["campaign"]["seeds"] = 1
    data["methods"] = [{"job": "synth_gains", "theorem": 1, "objective": "report", "label": label}]
    c = campaign_from_dict(data, source="labels.toml")
    run_campaign(c, tmp_path, scheduler="synchronous")
    write_summary(c, read_results(tmp_path), tmp_path)
    assert (tmp_path / "summary.html").stat().st_size > 0
    shown = _legend_label(label)
    assert len(shown.replace("\\$", "$")) <= 60 and shown.count("$") == shown.count("\\$")


@pytest.mark.parametrize(
    ("where", "value"),
    [
        ("label", "ends in NUL\x00"),
        ("label", "tab\there"),
        ("label", "x" * (MAX_LABEL + 1)),
        ("label", "   "),
        ("name", "two\nlines"),
        ("name", [1, 2]),
    ],
)
def test_a_name_that_cannot_be_shown_is_refused_with_its_key(where, value):
    data = json.loads(json.dumps(SMALL))
    if where == "label":
        data["methods"][0]["label"] = value
        key = "methods[0].label"
    else:
        data["campaign"]["name"] = value
        key = "campaign.name"
    with pytest.raises(SpecError, match=re.escape(key)):
        campaign_from_dict(data, source="names.toml")


def test_the_summary_lists_the_worst_cases_of_every_kind_of_failure(tmp_path):
    from optcoord.campaign.summary import write_summary

    c = campaign_from_dict(
        {**json.loads(json.dumps(SMALL)), "methods": [{"job": "synth_gains", "theorem": 1}]},
        source=str(tmp_path / "camp" / "c.toml"),
    )
    base = {k: None for k in COLUMNS} | {
        "method": c.methods[0].label, "job": "synth_gains", "status": "completed",
        "trusted": True, "hypotheses": True, "reached": True, "proof_points": True,
        "proof_genuine_failure": False, "margin": 0.1, "spread_half": 1e-2, "dwell_max": 1.0,
        "delay": 0.0, "seconds": 0.2, "message": "", "verdicts": "{}", "t_converged": 1.0,
    }  # fmt: skip
    rows = [
        base | {"seed": 0, "spread_final": 0.0, "holds": True},
        base | {"seed": 1, "spread_final": 5e-3, "reached": False, "holds": False},  # contracting
        base | {"seed": 2, "spread_final": 1e-2, "reached": False, "holds": False},  # stalled
        base | {"seed": 3, "spread_final": 0.0, "hypotheses": False, "margin": -0.2,
                "holds": False},
        base | {"seed": 4, "spread_final": 0.3, "trusted": False, "holds": False},
    ]  # fmt: skip
    rows = [r | {"key": f"k{r['seed']}"} for r in rows]
    table = pa.Table.from_pylist(rows, schema=schema())
    (tmp_path / "out").mkdir()
    data = write_summary(c, table, tmp_path / "out")
    classes = data["methods"][0]["worst_by_class"]
    assert {k: [w["seed"] for w in v] for k, v in classes.items()} == {
        "untrusted": [4],
        "hypotheses_violated": [3],
        "not_reached_still_contracting": [1],
        "not_reached_stalled": [2],
    }
    page = (tmp_path / "out" / "summary.html").read_text()
    # the campaign file relative to the page, in the text and in the reproduce commands
    assert str(tmp_path) not in page and "../camp/c.toml --seed 2" in page
    assert "2 of 4 trusted runs did not reach consensus by the horizon: 1 still" in page
    for heading in ("not trusted", "gain conditions violated", "still contracting", "stalled"):
        assert heading in page, heading
    assert "failure rate" in page and "Wilson" in page  # the terms are defined


def test_the_rates_figure_names_both_rates_whatever_the_first_method_has():
    from optcoord.campaign.summary_page import rates_figure

    rate = {"count": 1, "of": 4, "rate": 0.25, "ci95": [0.05, 0.7]}
    methods = [
        {"method": "check_completeness", "failure": rate},  # no consensus rate here
        {"method": "synth_gains", "failure": rate, "no_consensus": rate},
    ]
    ax = rates_figure(methods).axes[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "failure rate",
        "no consensus rate",
    ]


def test_the_summary_is_written_from_the_rows_so_far(tmp_path, capsys, monkeypatch):
    path = tmp_path / "c.json"
    path.write_text(json.dumps(SMALL))
    c = campaign_from_dict(SMALL, source=str(path))
    out = tmp_path / "out"
    run_campaign(c, out, scheduler="synchronous")
    table = read_results(out)
    # a campaign stopped after its first part: keep 7 of its 18 rows
    for part in (out / "results").glob("part-*.parquet"):
        part.unlink()
    writer = pa.Table.from_pylist(table.to_pylist()[:7], schema=schema())
    import pyarrow.parquet as pq

    pq.write_table(writer, out / "results" / "part-0.parquet")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the folder names its campaign file absolutely
    assert main(["campaign", "summary", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("7 of 18 tasks done so far")
    assert json.loads((out / "summary.json").read_text())["rows"] == 7
    path.write_text(json.dumps({**SMALL, "campaign": {"seeds": 2}}))  # the file changed
    assert main(["campaign", "summary", str(out)]) == 2
    assert "changed since" in capsys.readouterr().err
    assert main(["campaign", "summary", str(tmp_path)]) == 2  # not a results folder
    assert "campaign.json: missing" in capsys.readouterr().err
    assert main(["campaign", str(path)]) == 2  # running one needs --out
    assert "--out: required" in capsys.readouterr().err


def test_campaign_summary_without_its_folder_says_what_is_missing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["campaign", "summary"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "DIR: expected the results folder after `summary`" in err
