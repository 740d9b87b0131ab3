"""The README's Python blocks run as written (issue 9: snippets define every name they use)."""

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
