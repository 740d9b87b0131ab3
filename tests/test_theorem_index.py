"""docs/theorems.md: every function, test and study it names exists."""

import ast
import importlib
import re
from pathlib import Path

import pytest

from studies import STUDIES

ROOT = Path(__file__).parents[1]
ROWS = [
    line
    for line in (ROOT / "docs" / "theorems.md").read_text().splitlines()
    if line.startswith("| ") and not line.startswith("| result") and "---" not in line
]


def _names(cell: str) -> list[str]:
    return re.findall(r"`([^`]+)`", cell)


def _resolve(dotted: str) -> object:
    module, _, attr = dotted.rpartition(".")
    return getattr(importlib.import_module(module), attr)


def test_the_index_has_a_row_per_result():
    assert len(ROWS) >= 15
    for label in (
        "Definitions 2-3",
        "Theorem 1",
        "Theorem 2",
        "Theorem 3",
        "Theorem 4",
        "Theorem 5",
        "Lemma 1",
        "(29)-(30)",
        "Algorithm 1",
        "(41)",
        "Coverage",
    ):
        assert any(label in row for row in ROWS), label


@pytest.mark.parametrize("row", ROWS, ids=lambda r: r.split("|")[1].strip()[:40])
def test_every_named_function_test_and_study_resolves(row):
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert len(cells) == 5
    _, runs, checks, failing, study = cells
    for dotted in _names(runs) + [n for n in _names(checks) if "." in n and " " not in n]:
        assert callable(_resolve(dotted)), dotted
    assert any(n.startswith("verify.") for n in _names(checks)) or "no verify checker" in checks
    for node_id in _names(failing):
        path, _, name = node_id.partition("::")
        tree = ast.parse((ROOT / path).read_text())
        tests = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
        assert name in tests, node_id
    for name in _names(study):
        assert name in STUDIES, name
