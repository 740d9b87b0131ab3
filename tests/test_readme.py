"""The README's Python blocks run as written (snippets define every name they use)."""

import re
from pathlib import Path

import pytest

BLOCKS = re.findall(
    r"```python\n(.*?)```", (Path(__file__).parents[1] / "README.md").read_text(), re.S
)


def test_the_readme_has_python_blocks():
    assert BLOCKS


@pytest.mark.parametrize("code", BLOCKS, ids=lambda c: c.splitlines()[0][:40])
def test_readme_block_runs(code, capsys):
    exec(compile(code, "README.md", "exec"), {})  # the README is ours, not a user's file
    printed = capsys.readouterr().out.splitlines()
    assert printed[0] == "True [[0, 1, 0], [1, 2, 2]]"
    status, spread = printed[1].split(" ", 1)
    assert status == "completed" and float(spread.strip("[]")) < 1e-8


def test_the_tour_runs_as_written(tmp_path, capsys):
    """ring.toml is the README's two TOML blocks; the tour's commands give its verdicts."""
    from optcoord.cli import main

    text = (Path(__file__).parents[1] / "README.md").read_text()
    tour = text[text.index("## A five-minute tour") :]
    ring = tmp_path / "ring.toml"
    ring.write_text("\n".join(re.findall(r"```toml\n(.*?)```", tour, re.S)[:2]))
    assert main(["check", "completeness", str(ring)]) == 0
    assert capsys.readouterr().out.startswith("HOLDS: complete: the union of one period")
    assert main(["check", "completeness", str(ring), "--window", "1"]) == 1
    assert capsys.readouterr().out.startswith("DOES NOT HOLD: not complete")
    assert main(["synth", "gains", str(ring), "--theorem", "1", "--out", str(tmp_path / "r1")]) == 0
    out = capsys.readouterr().out
    assert out.startswith("simulated to t = 30 s (300 events); final spread [8.75264176e-09]")
    assert out.count("HOLDS:") == 3
    assert main(["check", "gains", str(ring), str(tmp_path / "r1"), "--json"]) == 0
