"""DESIGN.md: a checker never calls the code whose output it checks."""

import ast
from pathlib import Path

import pytest

FORBIDDEN = {
    "optcoord.gains",
    "optcoord.policy_iteration",
    "optcoord.qlearning",
    "optcoord.simulate",
    "optcoord.contacts",
    "optcoord.sign_consensus",
    "optcoord.pi_job",
}
VERIFY = sorted((Path(__file__).parents[1] / "verify").glob("*.py"))


@pytest.mark.parametrize("path", VERIFY, ids=lambda p: p.name)
def test_verify_modules_do_not_import_the_code_they_check(path):
    tree = ast.parse(path.read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            imported.add(node.module)
        elif isinstance(node, ast.Import):
            imported.update(a.name for a in node.names)
    assert not imported & FORBIDDEN, f"{path.name} imports {imported & FORBIDDEN}"


def test_the_guard_sees_every_checker():
    assert {p.name for p in VERIFY} >= {
        "completeness.py",
        "gain_conditions.py",
        "lyapunov.py",
        "optimality.py",
        "verdict.py",
    }
