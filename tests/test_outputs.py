"""Output directories: whole or nothing, replaced atomically when optcoord wrote them, refused
(or, with --force, written beside) when they hold a user's files; one writer at a time."""

import json
import multiprocessing
import os

import numpy as np
import pytest

from optcoord.cli import main
from optcoord.errors import OutputError
from optcoord.io.staged_output import (
    MANIFEST,
    claim_output,
    release_outputs,
    staged_directory,
)


def names(directory):
    return sorted(p.name for p in directory.iterdir())


def test_staged_directory_is_all_or_nothing(tmp_path):
    dest = tmp_path / "run"
    with pytest.raises(RuntimeError), staged_directory(dest) as stage:
        (stage / "a.txt").write_text("half")
        raise RuntimeError("solver crashed")
    assert not dest.exists()
    assert list(tmp_path.iterdir()) == []  # no staging debris, no lock file either
    with staged_directory(dest) as stage:
        (stage / "a.txt").write_text("whole")
    assert (dest / "a.txt").read_text() == "whole"
    manifest = json.loads((dest / MANIFEST).read_text())
    assert manifest["files"] == ["a.txt"] and manifest["written_by"].startswith("optcoord ")
    assert names(tmp_path) == ["run"]


def test_a_directory_optcoord_wrote_is_replaced_whole(tmp_path):
    dest = tmp_path / "run"
    with staged_directory(dest) as stage:
        (stage / "a.txt").write_text("first")
        (stage / "old.png").write_text("first")
    inode = os.stat(dest).st_ino
    with pytest.raises(RuntimeError), staged_directory(dest) as stage:
        (stage / "a.txt").write_text("second")
        raise RuntimeError
    assert (dest / "a.txt").read_text() == "first" and os.stat(dest).st_ino == inode
    with staged_directory(dest) as stage:
        (stage / "a.txt").write_text("second")
    assert names(dest) == [MANIFEST, "a.txt"]  # the first run's old.png went with it
    assert (dest / "a.txt").read_text() == "second"
    assert names(tmp_path) == ["run"]


def test_a_users_folder_is_refused_and_with_force_every_file_of_theirs_is_kept(tmp_path):
    dest = tmp_path / "mine"
    dest.mkdir()
    (dest / "notes.txt").write_text("mine")
    (dest / "a.txt").write_text("my own a.txt")
    with pytest.raises(OutputError, match=r"holds files optcoord did not write \(a.txt, notes"):
        with staged_directory(dest) as stage:
            (stage / "a.txt").write_text("new")
    assert names(dest) == ["a.txt", "notes.txt"]
    with staged_directory(dest, force=True) as stage:
        (stage / "a.txt").write_text("new")
        (stage / "b.txt").write_text("new")
    assert names(dest) == [MANIFEST, "a.txt", "a.txt.~1~", "b.txt", "notes.txt"]
    assert (dest / "a.txt.~1~").read_text() == "my own a.txt"
    assert (dest / "notes.txt").read_text() == "mine"
    with staged_directory(dest, force=True) as stage:  # again: optcoord's files are its own now
        (stage / "a.txt").write_text("newer")
    assert names(dest) == [MANIFEST, "a.txt", "a.txt.~1~", "notes.txt"]  # its b.txt removed
    assert (dest / "a.txt").read_text() == "newer"


@pytest.mark.parametrize(
    ("out", "fragment"),
    [
        ("", "expected a directory path, got an empty string"),
        ("a_file", "exists and is not a directory"),
        ("a_file/run", "cannot create its folder"),
    ],
)
def test_unusable_destinations_are_refused_before_any_work(out, fragment, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(OutputError, match=fragment) as info:
        claim_output(out)
    assert str(info.value).startswith(f"{out}:" if out else "--out")


def _hold_lock(path, ready, done):
    claim_output(path)
    ready.set()
    done.wait(30)
    release_outputs()


def test_a_second_writer_fails_at_once_with_a_clear_message(tmp_path):
    dest = tmp_path / "run"
    ctx = multiprocessing.get_context("fork")
    ready, done = ctx.Event(), ctx.Event()
    other = ctx.Process(target=_hold_lock, args=(str(dest), ready, done))
    other.start()
    try:
        assert ready.wait(30)
        with pytest.raises(OutputError, match="another optcoord run is writing this directory"):
            claim_output(dest)
    finally:
        done.set()
        other.join(30)
    claim_output(dest)  # free again once the other run ended
    release_outputs()
    assert list(tmp_path.iterdir()) == []


def test_the_cli_validates_out_before_computing(tmp_path, capsys):
    problem = tmp_path / "p.toml"
    problem.write_text("[network]\nmatrices = [[[1]]]\n")
    users = tmp_path / "results"
    users.mkdir()
    (users / "run.png").write_text("the user's figure")
    assert main(["synth", "gains", str(problem), "--out", str(users)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"optcoord: {users}: exists and holds files")
    assert (users / "run.png").read_text() == "the user's figure"
    assert main(["synth", "gains", str(problem), "--out", ""]) == 2
    assert "empty string" in capsys.readouterr().err


def test_the_weights_plot_names_every_line_or_says_how_many_there_are():
    from matplotlib.figure import Figure

    from optcoord.io.figures import LABELLED_LINES, plot_weights

    history = [[np.ones(4) * l, np.ones(3) * l] for l in range(5)]  # 7 lines
    ax = Figure().add_subplot()
    plot_weights(ax, history)
    assert len(ax.lines) == 7 and len(ax.get_legend().get_texts()) == 7
    many = [[np.ones(LABELLED_LINES + 1) * l] for l in range(3)]
    ax = Figure().add_subplot()
    plot_weights(ax, many)
    assert ax.get_legend() is None and ax.get_title() == "13 weights (one line each)"


def test_a_page_names_a_file_relative_to_itself_or_by_its_name(tmp_path):
    from optcoord.io.html_page import shown_path

    page = tmp_path / "runs" / "out"
    assert shown_path(str(tmp_path / "runs" / "c.toml"), page) == ("../c.toml", True)
    assert shown_path(str(tmp_path / "c.toml"), page) == ("../../c.toml", True)
    assert shown_path("/etc/elsewhere/deep/c.toml", page) == ("c.toml", False)
