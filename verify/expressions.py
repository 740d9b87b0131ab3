"""The checkers' own reading of expression strings (problem-file dynamics, value bases).

A string is parsed by :mod:`ast` and rebuilt node by node as a sympy expression; only numbers,
names given by the caller, ``+ - * / **``, unary signs and the functions of :data:`FUNCTIONS`
are accepted, so nothing in a string is ever executed.  This is a second, separate reading of
the grammar of ``docs/problem-files.md``: the checkers never use optcoord's parser, so that a
bug there cannot hide in the check.
"""

from __future__ import annotations

import ast
from collections.abc import Mapping
from typing import Any

import sympy

from verify.inputs import InvalidInput

__all__ = ["FUNCTIONS", "MAX_LENGTH", "to_sympy"]

FUNCTIONS: dict[str, Any] = {
    "sin": sympy.sin,
    "cos": sympy.cos,
    "tan": sympy.tan,
    "exp": sympy.exp,
    "log": sympy.log,
    "sqrt": sympy.sqrt,
    "tanh": sympy.tanh,
    "abs": sympy.Abs,
    "Abs": sympy.Abs,  # sympy's own spelling, as sympy.sstr writes it
    "sign": sympy.sign,
}
"""Functions a string may call."""

MAX_LENGTH = 20_000
"""Longest string accepted."""

_MAX_EXPONENT = 1_000

_OPERATORS: dict[type, Any] = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
}


def to_sympy(text: str, names: Mapping[str, Any], *, key: str = "expression") -> Any:
    """The sympy expression of ``text``, with each name replaced by ``names[name]``.

    Parameters
    ----------
    text : str
        For example ``"-x1 + x2"`` or ``"(d0 - d1)**2"``.
    names : mapping
        Every name the string may use, to a sympy object or a number (``pi`` is built in).
    key : str
        What the string is, for error messages.

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> to_sympy("2*x**2 - sin(x)", {"x": x})
    2*x**2 - sin(x)
    >>> to_sympy("__import__('os')", {})
    Traceback (most recent call last):
    ...
    verify.inputs.InvalidInput: expression: not allowed: a call of '__import__'
    """
    if not isinstance(text, str) or len(text) > MAX_LENGTH:
        raise InvalidInput(f"{key}: expected a string of at most {MAX_LENGTH} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise InvalidInput(f"{key}: not an expression: {text!r}") from exc
    return _build(tree.body, {**names, "pi": sympy.pi}, key)


def _build(node: ast.AST, names: Mapping[str, Any], key: str) -> Any:
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        return sympy.Integer(node.value) if isinstance(node.value, int) else sympy.Float(node.value)
    if isinstance(node, ast.Name):
        if node.id not in names:
            raise InvalidInput(f"{key}: unknown name {node.id!r}")
        return sympy.sympify(names[node.id])
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        inner = _build(node.operand, names, key)
        return -inner if isinstance(node.op, ast.USub) else inner
    if isinstance(node, ast.BinOp) and type(node.op) in _OPERATORS:
        return _OPERATORS[type(node.op)](
            _build(node.left, names, key), _build(node.right, names, key)
        )
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
        base, power = _build(node.left, names, key), _build(node.right, names, key)
        if power.is_number and abs(float(power)) > _MAX_EXPONENT:
            raise InvalidInput(f"{key}: exponent {power} is larger than {_MAX_EXPONENT}")
        return base**power
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and not node.keywords:
        if node.func.id not in FUNCTIONS:
            raise InvalidInput(f"{key}: not allowed: a call of {node.func.id!r}")
        if len(node.args) != 1:
            raise InvalidInput(f"{key}: {node.func.id} takes one argument")
        return FUNCTIONS[node.func.id](_build(node.args[0], names, key))
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
        raise InvalidInput(f"{key}: not allowed: a call of {node.func.id!r}")
    raise InvalidInput(f"{key}: not allowed: {type(node).__name__}")
