"""Hostile files and faults, round two: every input exits 2 with one line naming the file and
the key, reads are bounded and refuse non-regular files, expressions are bounded by the work
they cause, and nothing is written where it should not be."""

import csv
import io
import json
import os
import resource
import signal
import subprocess
import sys
import time
import tomllib
import zipfile

import numpy as np
import pytest

from optcoord import interrupts
from optcoord.cli import main
from optcoord.io.examples import example_path
from optcoord.io.npz import read_npz
from optcoord.limits import Limits, using
from optcoord.model.expressions import is_variable_name, parse_expression

EXE = os.path.join(os.path.dirname(sys.executable), "optcoord")
SEQUENCE = example_path("report_sequence_5.toml")


def run(argv, capsys):
    status = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    return status, err


def one_line(status, lines, *fragments):
    assert status == 2, lines
    assert len(lines) == 1, lines
    assert "Traceback" not in lines[0]
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


# ---- reading files ---------------------------------------------------------------------


def test_a_fifo_is_refused_at_once_wherever_a_file_is_read(tmp_path):
    """A named pipe as the problem file, as run.npz or as --data: refused from its status, in a
    process of its own (a blocking open would hang the test, so the test bounds the wait)."""
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    os.mkfifo(run_dir / "run.npz")
    data = tmp_path / "data.npz"
    os.mkfifo(data)
    for argv, shown in [
        (["check", "completeness", str(fifo)], str(fifo)),
        (["check", "gains", str(SEQUENCE), str(run_dir)], "run.npz"),
        (
            [
                "pi",
                str(example_path("report_mpi_ring.toml")),
                "--data",
                str(data),
                "--out",
                str(tmp_path / "o"),
            ],
            str(data),
        ),
    ]:
        done = subprocess.run([EXE, *argv], capture_output=True, text=True, timeout=60)
        lines = done.stderr.strip().splitlines()
        one_line(done.returncode, lines, shown, "named pipe (FIFO)")


def test_run_json_linked_to_a_device_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["synth", "gains", str(SEQUENCE), "--out", str(out)]) == 0
    (out / "run.json").unlink()
    os.symlink("/dev/zero", out / "run.json")
    one_line(*run(["check", "gains", str(SEQUENCE), str(out)], capsys), "run.json", "a device")


def test_a_bom_is_accepted_and_utf16_is_named(tmp_path, capsys):
    text = SEQUENCE.read_text()
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert run(["check", "completeness", str(bom)], capsys)[0] == 0
    data = tomllib.loads(text)
    bom_json = tmp_path / "bom.json"
    bom_json.write_bytes(b"\xef\xbb\xbf" + json.dumps(data).encode())
    assert run(["check", "completeness", str(bom_json)], capsys)[0] == 0
    wide = tmp_path / "wide.toml"
    wide.write_bytes(text.encode("utf-16"))
    one_line(*run(["check", "completeness", str(wide)], capsys), str(wide), "UTF-16")


def test_a_repeated_json_key_is_refused_with_its_name(tmp_path, capsys):
    text = json.dumps(tomllib.loads(SEQUENCE.read_text()))
    path = tmp_path / "twice.json"
    path.write_text(text.replace('"dwell": 0.1', '"dwell": 0.1, "dwell": 0.2'))
    one_line(*run(["check", "completeness", str(path)], capsys), str(path), "dwell", "twice")


def _npz(**arrays):
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return buffer.getvalue()


def test_every_flipped_byte_of_an_npz_record_is_a_named_error_or_the_same_arrays():
    """Each byte of a compressed archive flipped in turn: never anything but a SpecError (a
    flipped byte once surfaced as zlib.error), and what is read is the arrays written or a
    refusal (the CRC checks the data)."""
    from optcoord.errors import SpecError

    arrays = {"t": np.linspace(0, 1, 5), "x": np.arange(10.0).reshape(5, 2, 1)}
    raw = _npz(**arrays)
    outcomes = {"refused": 0, "same": 0}
    for at in range(len(raw)):
        damaged = bytearray(raw)
        damaged[at] ^= 0x10
        try:
            read = read_npz(bytes(damaged), "rec.npz", "record_bytes")
        except SpecError as exc:
            assert str(exc).startswith("rec.npz")
            outcomes["refused"] += 1
            continue
        # a byte the reader does not use (a timestamp), or the directory's count of entries (a
        # missing array is then the record's own error): what is read is what was written
        assert set(read) <= set(arrays) and all(np.array_equal(read[k], arrays[k]) for k in read)
        outcomes["same"] += 1
    assert outcomes["refused"] > len(raw) // 2


def test_an_npz_header_that_declares_more_than_the_member_holds_is_refused_unallocated():
    from optcoord.errors import SpecError

    member = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        member, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)}
    )
    member.write(b"\0" * 64)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("x.npy", member.getvalue())
    with pytest.raises(SpecError, match=r"x: the header declares 8000000000000 bytes"):
        read_npz(buffer.getvalue(), "rec.npz", "record_bytes")


def test_a_csv_field_past_the_csv_module_limit_names_its_row(tmp_path, capsys):
    path = tmp_path / "rec.csv"
    rows = ["episode,t,agent,x0,u0", "0,0.0,0,1.0,0.0", f'0,0.1,0,"{"9" * 200_000}",0.0']
    path.write_text("\n".join(rows) + "\n")
    one_line(
        *run(
            [
                *["pi", str(example_path("report_mpi_ring.toml"))],
                *["--data", str(path), "--out", str(tmp_path / "o")],
            ],
            capsys,
        ),
        str(path),
        "row 3",
        "CSV",
    )
    assert csv.field_size_limit() == 131_072  # the limit stays the module's own


def test_a_corrupt_campaign_json_on_resume_is_named(tmp_path, capsys):
    out = tmp_path / "c"
    (out / "results").mkdir(parents=True)
    for text in ["{not json", "[1, 2]", '{"digest": 5}']:
        (out / "campaign.json").write_text(text)
        campaign = str(example_path("campaign_small.toml"))
        one_line(*run(["campaign", campaign, "--out", str(out)], capsys), "campaign.json")


def test_an_empty_campaign_out_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    campaign = str(example_path("campaign_small.toml"))
    one_line(*run(["campaign", campaign, "--out", ""], capsys), "--out", "empty")
    assert list(tmp_path.iterdir()) == []


def test_a_second_campaign_on_the_same_folder_is_refused_at_once(tmp_path, capsys):
    from optcoord.io.staged_output import lock_output, release_outputs

    out = tmp_path / "c"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from optcoord.io.staged_output import lock_output; "
            f"lock_output({str(out)!r}); print('held', flush=True); time.sleep(60)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        campaign = str(example_path("campaign_small.toml"))
        one_line(*run(["campaign", campaign, "--out", str(out)], capsys), "another optcoord run")
        assert not out.exists()
    finally:
        holder.kill()
        holder.wait()
    lock_output(out)  # free again once the holder is gone
    release_outputs()


def test_a_file_size_limit_during_synth_gains_names_the_output(tmp_path, capsys):
    """A file size limit (``ulimit -f``) during ``synth gains``: one line naming --out, and no
    directory left; the same run without the limit succeeds."""
    out = tmp_path / "run"

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))

    done = subprocess.run(
        [EXE, "synth", "gains", str(SEQUENCE), "--out", str(out)],
        capture_output=True,
        text=True,
        preexec_fn=small_files,
        timeout=120,
    )
    lines = done.stderr.strip().splitlines()
    one_line(done.returncode, lines, str(out), "cannot write the result", "too large")
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == []  # no staging directory, no lock left


def test_record_checks_its_folder_before_simulating(tmp_path, capsys, monkeypatch):
    import errno
    import tempfile

    from optcoord.jobs import record

    simulated = []
    monkeypatch.setattr(record, "make_record", lambda *a: simulated.append(a))
    real = tempfile.mkstemp

    def read_only(*args, dir=None, **kwargs):
        if dir is not None and str(dir).startswith(str(tmp_path)):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS))
        return real(*args, dir=dir, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", read_only)
    target = tmp_path / "rec.npz"
    argv = ["record", str(example_path("report_mpi_ring.toml")), "--out", str(target)]
    one_line(*run(argv, capsys), str(target), "Read-only file system")
    assert simulated == []


# ---- expressions and names -------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("(x+1)**(999*999)", "constant exponents"),
        ("(x+y+1)**1000", "expression_degree"),
        ("(x+y+1)**90*(x+2)**5", "expression_terms"),
        ("\uff58 + 1", "FULLWIDTH LATIN SMALL LETTER X"),
        ("\U0001d465", "MATHEMATICAL ITALIC SMALL X"),
        ("\u0445 + 1", "CYRILLIC SMALL LETTER HA"),
    ],
)
def test_expressions_are_bounded_by_their_work_and_refused_when_not_ascii(text, fragment):
    from optcoord.errors import ExpressionError

    with pytest.raises(ExpressionError, match=fragment):
        parse_expression(text, {"x", "y"})


def test_the_expansion_bounds_are_upper_bounds_of_what_sympy_expands():
    """The term bound against sympy's own expansion (an independent count), on expressions
    small enough to expand: never below it, and exact for a sum of distinct symbols raised to
    a power (the multinomial count)."""
    import ast

    import sympy

    from optcoord.model.expression_size import expanded_size

    x, y, z = sympy.symbols("x y z")
    for text, exact in [
        ("(x+y+z)**7", True),
        ("(x+y)**5*(z+1)**3", True),
        ("(x+1)**4/(y+2)**3", False),
        ("sin(x+y)**3 + (x-z)**2", False),
        ("x**3*y**2 - 4", True),
    ]:
        e = parse_expression(text, {"x", "y", "z"})
        tree = ast.parse(text, mode="eval").body
        terms, degree = expanded_size(tree, _exponents(tree))
        expanded = sympy.expand(e.to_sympy({"x": x, "y": y, "z": z}))
        numerator = sympy.fraction(sympy.together(expanded))[0]
        count = len(sympy.Add.make_args(sympy.expand(numerator)))
        assert terms >= count, text
        if exact:
            assert terms == count, text
            assert degree == sympy.Poly(expanded, x, y, z).total_degree(), text


def _exponents(tree):
    import ast

    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            if isinstance(node.right, ast.Constant):
                out[id(node)] = node.right.value
    return out


def test_the_expansion_limits_can_be_raised():
    with using(Limits(expression_degree=2000, expression_terms=10**6)):
        parse_expression("(x+y+1)**1000", {"x", "y"})


@pytest.mark.parametrize("name", ["\uff58", "\U0001d465", "\u0445", "lambda", "t", "pi", "1x"])
def test_look_alike_and_reserved_variable_names_are_refused(name):
    assert not is_variable_name(name)
    assert is_variable_name("x1") and is_variable_name("theta_dot")


def test_a_look_alike_state_name_in_a_problem_file_names_its_key(tmp_path, capsys):
    path = tmp_path / "agent.toml"
    path.write_text(
        "[network]\nmatrices = [[[1, 1], [1, 1]]]\n[[agents]]\n"
        'state = ["\uff58"]\ninput = ["u"]\nf = ["u"]\ng = [["1"]]\ncount = 2\n'
        "initial = [[0.5], [0.2]]\n"
    )
    one_line(*run(["check", "completeness", str(path)], capsys), str(path), "state")


def test_a_subnormal_dwell_or_delay_is_refused_with_its_key(tmp_path, capsys):
    text = SEQUENCE.read_text()
    for change, key in [
        (("dwell = 0.1", "dwell = 1e-310"), "network.dwell"),
        (("dwell = 0.1", "dwell = 0.1\ndelay = 1e-320"), "network.delay"),
        (("dwell = 0.1", "dwell = 0.1\ndwell_lower = 1e-315"), "network.dwell_lower"),
    ]:
        path = tmp_path / "sub.toml"
        path.write_text(text.replace(*change))
        one_line(*run(["check", "completeness", str(path)], capsys), str(path), key)


# ---- time budget and interrupts --------------------------------------------------------


def test_a_command_past_its_time_budget_exits_2_with_nothing_written(tmp_path, capsys):
    slow = tmp_path / "slow.toml"
    slow.write_text(SEQUENCE.read_text().replace("dwell = 0.1", "dwell = 0.001"))
    out = tmp_path / "run"
    argv = ["synth", "gains", str(slow), "--horizon", "500", "--out", str(out)]
    status, lines = run([*argv, "--limit", "seconds=1.5"], capsys)
    one_line(status, lines, "time budget seconds = 1.5", "--limit seconds=VALUE")
    assert not out.exists() and list(tmp_path.iterdir()) == [slow]


def test_the_alarm_is_cancelled_when_the_command_ends():
    with interrupts.handling(), interrupts.time_budget(30):
        assert signal.getitimer(signal.ITIMER_REAL)[0] > 0
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


def test_a_signal_after_the_commit_is_ignored_and_one_before_cancels_it():
    """The late-interrupt contract, in process: during and after ``committing`` a signal is
    ignored; before it, the commit does not happen.  (Native libraries leave threads behind, so
    a signal sent to the process may be delivered through any of them: a thread's signal mask
    would not hold it back, the handler does.)"""
    import numpy  # noqa: F401  (BLAS threads of its own)

    published = []
    with interrupts.handling():
        with interrupts.committing():
            os.kill(os.getpid(), signal.SIGINT)  # during the commit: ignored
            time.sleep(0.05)
            published.append("result")
        os.kill(os.getpid(), signal.SIGTERM)  # after it: ignored too
        time.sleep(0.05)
        assert interrupts.committed() and interrupts.received() is None
    assert published == ["result"]
    with pytest.raises(KeyboardInterrupt), interrupts.handling():
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1)
    with interrupts.handling():
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)
        with pytest.raises(KeyboardInterrupt), interrupts.committing():
            published.append("never")
    assert published == ["result"]


def test_an_interrupt_during_start_up_is_one_line(tmp_path):
    """SIGINT while the command imports its libraries (before the run's own handlers; the
    interpreter's own first tens of milliseconds, before optcoord's code runs, are not
    covered)."""
    for delay in (0.4, 0.8):
        proc = subprocess.Popen(
            [EXE, "synth", "gains", str(SEQUENCE), "--out", str(tmp_path / "run")],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        if proc.returncode == 0:  # it finished first: then the run is complete
            assert (tmp_path / "run" / "run.json").is_file()
            continue
        assert proc.returncode == 130, err
        assert err.strip().splitlines() == [
            "optcoord: interrupted by SIGINT; no result was written"
        ]
        assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("moment", ["rows kept", "workers starting"])
def test_ctrl_c_to_a_campaigns_process_group_prints_one_line(tmp_path, moment):
    """A terminal's Ctrl-C signals every process of the group, the Dask workers too: only the
    campaign's own line is printed, and the finished rows are kept.  Sent after the first rows,
    or while the workers are still importing (0.5 s after the cluster's start opened the
    workers' log): their output goes to ``workers.log``, and the signal stops the campaign once
    the cluster is up."""
    out = tmp_path / "c"
    proc = subprocess.Popen(
        [
            EXE,
            "campaign",
            str(example_path("campaign_small.toml")),
            "--out",
            str(out),
            "--workers",
            "2",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )

    def seen() -> bool:
        if moment == "rows kept":
            return bool(list((out / "results").glob("part-*.parquet")))
        return (out / "workers.log").exists()

    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not seen():
        time.sleep(0.05)
    assert seen(), moment
    if moment == "workers starting":
        time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    lines = err.strip().splitlines()
    assert proc.returncode == 130, err
    assert len(lines) == 1 and "finished rows are kept" in lines[0], err


def test_a_planted_or_damaged_results_part_is_named(tmp_path, capsys):
    from optcoord.campaign.rows import read_results
    from optcoord.errors import SpecError

    folder = tmp_path / "results"
    folder.mkdir()
    os.mkfifo(folder / "part-1.parquet")
    with pytest.raises(SpecError, match=r"part-1\.parquet: expected a results part"):
        read_results(tmp_path)
    (folder / "part-1.parquet").unlink()
    (folder / "part-2.parquet").write_bytes(b"PAR1 not really")
    with pytest.raises(SpecError, match="a results part cannot be read"):
        read_results(tmp_path)
