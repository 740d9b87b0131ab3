"""Progress bars: on standard error, only on a terminal, never with --quiet; results on stdout."""

import re

import pytest

from optcoord import progress
from optcoord.cli import main
from optcoord.io.examples import example_path


@pytest.fixture
def terminal(monkeypatch):
    """Standard error is a terminal (pytest's capture is not one)."""
    monkeypatch.setattr(progress, "_on_terminal", lambda: True)
    yield
    progress.set_quiet(False)


def run(argv, capsys):
    status = main(argv)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


@pytest.mark.parametrize(
    ("argv", "bar"),
    [
        (["synth", "gains", str(example_path("report_sequence_5.toml"))], "simulating"),
        (["pi", str(example_path("game_linear.toml"))], "policy iteration"),
        (["optimality", str(example_path("game_linear.toml"))], "comparing iterates"),
    ],
)
def test_a_long_command_draws_its_bar_on_stderr_on_a_terminal(
    argv, bar, tmp_path, capsys, terminal
):
    status, out, err = run([*argv, "--out", str(tmp_path / "o")], capsys)
    assert status in (0, 1)
    assert bar in err and "wrote" in out  # the bar on stderr, the results on stdout
    assert bar not in out


@pytest.mark.parametrize(
    "argv",
    [
        ["synth", "gains", str(example_path("report_sequence_5.toml"))],
        ["pi", str(example_path("game_linear.toml"))],
    ],
)
def test_quiet_or_not_on_a_terminal_draws_nothing(argv, tmp_path, capsys, monkeypatch):
    status, out, err = run([*argv, "--out", str(tmp_path / "a")], capsys)  # not a terminal
    assert status in (0, 1) and err == "" and "wrote" in out
    monkeypatch.setattr(progress, "_on_terminal", lambda: True)
    status, out, err = run([*argv, "--quiet", "--out", str(tmp_path / "b")], capsys)
    assert status in (0, 1) and err == "" and "wrote" in out
    progress.set_quiet(False)


def test_a_bar_is_silent_unless_enabled(capsys, monkeypatch):
    monkeypatch.setattr(progress, "_on_terminal", lambda: False)
    with progress.bar(3, "work") as bar:
        bar.update(3)
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(progress, "_on_terminal", lambda: True)
    with progress.bar(3, "work") as bar:
        bar.update(3)
    assert "work" in capsys.readouterr().err


def test_off_a_terminal_a_plain_line_is_printed_and_quiet_silences_it(capsys, monkeypatch):
    monkeypatch.setattr(progress, "_on_terminal", lambda: False)
    progress.line("demo: study example1 done in 2.4 s (1 of 13)")
    assert capsys.readouterr().err == "demo: study example1 done in 2.4 s (1 of 13)\n"
    progress.set_quiet(True)
    progress.line("nothing")
    progress.set_quiet(False)
    monkeypatch.setattr(progress, "_on_terminal", lambda: True)  # the bar says it there
    progress.line("nothing")
    assert capsys.readouterr().err == ""


def on_a_terminal(argv, cwd):
    """Run the command with stderr on a 40 x 120 pseudo-terminal; what it drew there."""
    import fcntl
    import os
    import pty
    import select
    import struct
    import subprocess
    import sys
    import termios
    from pathlib import Path

    exe = Path(sys.executable).with_name("optcoord")
    command = [str(exe)] if exe.exists() else [sys.executable, "-m", "optcoord.cli"]
    primary, secondary = pty.openpty()
    fcntl.ioctl(secondary, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
    proc = subprocess.Popen([*command, *argv], cwd=cwd, stdout=subprocess.PIPE, stderr=secondary)
    os.close(secondary)
    out, _ = proc.communicate(timeout=120)
    drawn = b""
    while select.select([primary], [], [], 0.2)[0]:
        try:
            chunk = os.read(primary, 65536)
        except OSError:
            break
        if not chunk:
            break
        drawn += chunk
    os.close(primary)
    return proc.returncode, out.decode(), drawn.decode(errors="replace")


def test_a_real_terminal_gets_the_bar_and_quiet_silences_it(tmp_path):
    # no monkeypatching: the command's own stderr (wrapped by optcoord.interrupts) is a tty
    argv = ["synth", "gains", str(example_path("report_sequence_5.toml"))]
    status, out, drawn = on_a_terminal([*argv, "--out", "a"], tmp_path)
    assert status == 0 and "wrote a/run.npz" in out and "simulating" in drawn
    # the simulated seconds against the horizon, rounded, with the time left
    assert re.search(r"\d+\.\d\d/30\.00 s \[\d\d:\d\d<", drawn), drawn[-300:]
    assert "0000000" not in drawn
    status, out, drawn = on_a_terminal([*argv, "--quiet", "--out", "b"], tmp_path)
    assert status == 0 and "wrote b/run.npz" in out and drawn == ""
