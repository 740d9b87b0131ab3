import pytest

from optcoord.io.staged_output import staged_directory


def test_staged_directory_is_all_or_nothing(tmp_path):
    dest = tmp_path / "run"
    with pytest.raises(RuntimeError), staged_directory(dest) as stage:
        (stage / "a.txt").write_text("half")
        raise RuntimeError("solver crashed")
    assert not dest.exists()
    assert list(tmp_path.iterdir()) == []  # no staging debris either
    with staged_directory(dest) as stage:
        (stage / "a.txt").write_text("whole")
    assert (dest / "a.txt").read_text() == "whole"


def test_existing_directory_keeps_unrelated_files_and_old_results_on_failure(tmp_path):
    dest = tmp_path / "run"
    dest.mkdir()
    (dest / "notes.txt").write_text("mine")
    (dest / "a.txt").write_text("old")
    with pytest.raises(RuntimeError), staged_directory(dest) as stage:
        (stage / "a.txt").write_text("new")
        raise RuntimeError
    assert (dest / "a.txt").read_text() == "old"
    with staged_directory(dest) as stage:
        (stage / "a.txt").write_text("new")
    assert (dest / "a.txt").read_text() == "new"
    assert (dest / "notes.txt").read_text() == "mine"
