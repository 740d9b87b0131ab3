"""Progress bars: on standard error, only on a terminal, never with --quiet; results on stdout."""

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
