"""Records of trajectories (docs/records.md): the NPZ and CSV forms are equivalent, and every
validation names the file, the place and what was expected."""

import numpy as np
import pytest

from optcoord import limits
from optcoord.errors import SpecError
from optcoord.io.records import Record, read_record, write_record


def sample(leader=True, episodes=(0, 0, 0, 1, 1)):
    rng = np.random.default_rng(3)
    size = len(episodes)
    t = np.array([0.0, 0.1, 0.2, 0.0, 0.05])[:size]
    return Record.from_arrays(
        t,
        rng.normal(size=(size, 3, 2)),
        rng.normal(size=(size, 3, 1)),
        episode=np.array(episodes),
        x0=rng.normal(size=(size, 2)) if leader else None,
    )


@pytest.mark.parametrize("leader", [True, False])
def test_npz_and_csv_hold_the_same_record_to_the_bit(tmp_path, leader):
    rec = sample(leader)
    write_record(tmp_path / "r.npz", rec)
    write_record(tmp_path / "r.csv", rec)
    a, b = read_record(tmp_path / "r.npz"), read_record(tmp_path / "r.csv")
    for got in (a, b):
        for key in ("t", "x", "u", "episode"):
            np.testing.assert_array_equal(getattr(got, key), getattr(rec, key))
        if leader:
            np.testing.assert_array_equal(got.leader, rec.leader)
        else:
            assert got.leader is None
    assert [(s.start, s.stop) for s in a.episodes()] == [(0, 3), (3, 5)]
    text = (tmp_path / "r.csv").read_text().splitlines()
    assert text[0] == "episode,t,agent,x0,x1,u0"
    assert (text[1].split(",")[2] == "-1") == leader  # the leader row first, inputs empty
    if leader:
        assert text[1].endswith(",")


def test_the_example_of_the_docs_reads(tmp_path):
    path = tmp_path / "two.csv"
    path.write_text(
        "episode,t,agent,x0,u0\n0,0.0,0,1.0,-1.0\n0,0.0,1,2.0,0.5\n0,0.1,0,0.9,-0.9\n0,0.1,1,2.05,0.4\n"
    )
    rec = read_record(path)
    np.testing.assert_array_equal(rec.x[:, :, 0], [[1.0, 2.0], [0.9, 2.05]])
    np.testing.assert_array_equal(rec.u[:, :, 0], [[-1.0, 0.5], [-0.9, 0.4]])


NPZ_CASES = [
    ({"t": None}, "t", "missing"),
    ({"t": np.array([0.0])}, "t", "T >= 2"),
    ({"x": np.zeros((4, 3, 2))}, "x", "expected shape (5, N, n)"),
    ({"u": np.zeros((5, 2, 1))}, "u", "expected shape (5, 3, m)"),
    ({"u": np.full((5, 3, 1), np.nan)}, "u[0, 0, 0]", "finite"),
    ({"episode": np.array([0, 0, 1, 1, 0])}, "episode", "episode 0 is split"),
    ({"episode": np.array([0.5, 0, 0, 1, 1])}, "episode", "integers"),
    ({"t": np.array([0.0, 0.1, 0.1, 0.0, 0.05])}, "t[2]", "increase within an episode"),
    ({"x0": np.zeros((5, 3))}, "x0", "expected shape (5, 2)"),
    ({"extra": np.zeros(2)}, "extra", "unknown array"),
    ({"x": np.zeros((5, 3, 2), dtype=complex)}, "x", "real numbers"),
]


@pytest.mark.parametrize(("change", "key", "fragment"), NPZ_CASES)
def test_bad_npz_records_are_refused_naming_the_place(tmp_path, change, key, fragment):
    rec = sample()
    arrays = {"t": rec.t, "x": rec.x, "u": rec.u, "episode": rec.episode, "x0": rec.leader}
    arrays.update(change)
    path = tmp_path / "bad.npz"
    np.savez(path, **{k: v for k, v in arrays.items() if v is not None})
    with pytest.raises(SpecError) as err:
        read_record(path)
    assert str(err.value).startswith(f"{path}: {key}: ") and fragment in str(err.value)


def test_pickles_and_other_files_are_refused(tmp_path):
    path = tmp_path / "p.npz"
    np.savez(
        path, t=np.array([0.0, 1.0], dtype=object), x=np.zeros((2, 1, 1)), u=np.zeros((2, 1, 1))
    )
    with pytest.raises(SpecError, match="pickles"):
        read_record(path)
    (tmp_path / "text.npz").write_text("t,x\n")
    with pytest.raises(SpecError, match=r"not an NPZ file \(a CSV record needs the .csv suffix\)"):
        read_record(tmp_path / "text.npz")


HEADER = "episode,t,agent,x0,u0\n"
CSV_CASES = [
    ("t,episode,agent,x0,u0\n", "row 1", "expected the header"),
    ("episode,t,agent,x0,x2,u0\n", "row 1", "episode,t,agent,x0,x1,u0"),
    (HEADER + "0,0.0,0,1.0\n", "row 2", "expected 5 fields, got 4"),
    (HEADER + "0,zero,0,1.0,1.0\n", "row 2", "expected numbers"),
    (HEADER + "0,0.0,-2,1.0,1.0\n", "row 2", "agent -2"),
    (HEADER + "0,0.0,-1,1.0,1.0\n", "row 2", "leader row (agent -1) has no inputs"),
    (HEADER + "0,0.0,0,nan,1.0\n", "row 2", "finite"),
    (HEADER + "0,0.0,0,1.0,1.0\n0,0.0,0,1.0,1.0\n", "row 3", "appears twice"),
    (
        HEADER + "0,0.0,0,1,1\n0,0.0,1,1,1\n0,0.1,1,1,1\n",
        "episode 0, t = 0.1",
        "agent 0 is missing",
    ),
    (HEADER, "row 2", "no samples"),
    (HEADER + "0,0.0,0,1,1\n0,0.1,0,1,1\n1,0.0,0,1,1\n0,0.2,0,1,1\n", "episode", "split"),
]


@pytest.mark.parametrize(("text", "key", "fragment"), CSV_CASES)
def test_bad_csv_records_are_refused_naming_the_row(tmp_path, text, key, fragment):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(SpecError) as err:
        read_record(path)
    assert str(err.value).startswith(f"{path}: {key}: ") and fragment in str(err.value)


@pytest.mark.parametrize(
    ("want", "key", "fragment"),
    [
        ({"n_agents": 4}, "x", "the problem has 4 agents, the record 3"),
        ({"n_states": 1}, "x", "1 states per agent"),
        ({"n_inputs": 2}, "u", "2 inputs per agent"),
        ({"min_samples": 3}, "episode", "episode 1 (the 2th) has 2 sample(s)"),
    ],
)
def test_a_record_that_does_not_fit_the_problem_is_refused(want, key, fragment):
    options = {"n_agents": 3, "n_states": 2, "n_inputs": 1, "leader": True, **want}
    with pytest.raises(SpecError) as err:
        sample().check_against(**options)
    assert f": {key}: " in str(err.value) and fragment in str(err.value)


def test_a_leader_problem_needs_the_leader_states():
    with pytest.raises(SpecError, match="x0: the problem has a leader"):
        sample(leader=False).check_against(n_agents=3, n_states=2, n_inputs=1, leader=True)
    sample().check_against(n_agents=3, n_states=2, n_inputs=1, leader=True)  # fits


def test_the_record_size_is_bounded_before_reading(tmp_path):
    path = tmp_path / "r.npz"
    write_record(path, sample())
    with (
        limits.using(limits.Limits(record_bytes=100)),
        pytest.raises(SpecError, match="record_bytes"),
    ):
        read_record(path)


def test_writing_never_overwrites_and_leaves_nothing_half_written(tmp_path, monkeypatch):
    path = tmp_path / "r.npz"
    path.write_bytes(b"the user's file")
    with pytest.raises(SpecError, match="exists"):
        write_record(path, sample())
    assert path.read_bytes() == b"the user's file"

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez_compressed", broken)
    with pytest.raises(OSError, match="disk full"):
        write_record(path, sample(), force=True)
    assert path.read_bytes() == b"the user's file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.npz"]  # no temporary left


def test_the_notebook_snippet_of_the_docs_runs():
    import re
    from pathlib import Path

    doc = (Path(__file__).parents[1] / "docs" / "records.md").read_text()
    (snippet,) = re.findall(r"```python\n(.*?)```", doc, re.S)
    scope: dict = {}
    exec(snippet, scope)
    assert scope["record"].x.shape == (11, 2, 1) and len(scope["record"].episodes()) == 1
