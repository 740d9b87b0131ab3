"""Readable sizes: modules of at most 500 lines; functions over 60 lines of code (the
docstring aside) only with a comment that says why."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
SOURCES = sorted(p for pkg in ("optcoord", "verify", "studies") for p in (ROOT / pkg).rglob("*.py"))


def long_functions(source: str) -> list[tuple[str, int]]:
    """(name, code lines) of the functions over 60 lines without a 'Long on purpose' comment."""
    lines = source.splitlines()
    out = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        body = node.body
        first = body[0]
        if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and len(body) > 1:
            first = body[1]
        size = (node.end_lineno or node.lineno) - first.lineno + 1
        said = any("Long on purpose" in ln for ln in lines[node.lineno - 1 : first.lineno])
        if size > 60 and not said:
            out.append((node.name, size))
    return out


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_module_size_and_long_functions(path):
    source = path.read_text()
    assert len(source.splitlines()) <= 500
    assert long_functions(source) == []


def test_the_size_check_sees_a_long_function():
    body = "\n".join(f"    x{i} = {i}" for i in range(61))
    assert long_functions(f"def f():\n    '''doc'''\n{body}\n") == [("f", 61)]
    said = f"def f():\n    '''doc'''\n    # Long on purpose: a test.\n{body}\n"
    assert long_functions(said) == []
