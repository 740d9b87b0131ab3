"""Whitelisting parser for the expression strings of problem files.

Grammar (docs/problem-files.md, "Expressions"): numbers, names, ``+ - * / **``, unary minus
and plus, the functions ``sin cos tan exp log sqrt tanh abs sign`` of one argument,
parentheses, and - where the caller allows it - a neighbour's variable ``x1[j]`` with an
integer literal j.

The text is turned into a syntax tree by :func:`ast.parse` (which only parses; nothing is
compiled to code or run) and every node is checked against the whitelist.  Anything else -
attribute access, calls of other names, lambdas, comprehensions, subscripts of expressions,
strings, comparisons - raises :class:`~optcoord.errors.ExpressionError` naming the offending
token.  A checked tree is folded into sympy or CasADi by the same walk, so the two backends
cannot disagree about what an expression means.
"""

from __future__ import annotations

import ast
import keyword
import math
import unicodedata
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, cast

from optcoord import limits
from optcoord.errors import ExpressionError
from optcoord.model.expression_size import expanded_size

__all__ = [
    "FUNCTIONS",
    "MAX_EXPONENT",
    "MAX_LENGTH",
    "Expression",
    "is_variable_name",
    "parse_expression",
]

FUNCTIONS = ("sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "abs", "sign")
"""Names callable in an expression, each with one argument."""

CONSTANTS = {"pi": math.pi}
"""Named constants available in every expression."""

MAX_LENGTH = 10_000
"""Longest expression string accepted by default, in characters (the ``expression_length``
limit of :mod:`optcoord.limits` is the one in force)."""

MAX_DEPTH = 200
"""Deepest nesting accepted by default (the ``expression_depth`` limit is the one in force)."""

MAX_CONSTANT = 1e100
"""Largest magnitude of a constant sub-expression: ``1e400``, ``9**999`` or ``exp(500)`` are
load errors, not infinities discovered during a run."""

MAX_EXPONENT = 1_000
"""Largest magnitude of a constant exponent (keeps sympy from expanding ``9**9**9``)."""

_BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_ARITHMETIC: dict[type[ast.operator], Callable[[float, float], Any]] = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}
_MATH: dict[str, Callable[[float], float]] = {
    "sin": math.sin,
    "cos": math.cos,
    "tan": math.tan,
    "exp": math.exp,
    "log": math.log,
    "sqrt": math.sqrt,
    "tanh": math.tanh,
    "abs": abs,
    "sign": lambda v: float(v > 0) - float(v < 0),
}
_UNARY = {ast.USub: "-", ast.UAdd: "+"}


def _describe(node: ast.AST) -> str:
    """The user's own text for a node, for error messages."""
    try:
        return ast.unparse(node)
    except Exception:  # pragma: no cover - unparse handles every node ast.parse makes
        return type(node).__name__


@dataclass(frozen=True)
class Expression:
    """A checked expression.

    Attributes
    ----------
    text : str
        The expression as written.
    names : frozenset of str
        Plain names used (functions and constants excluded).
    indexed : frozenset of (str, int)
        Neighbour variables ``name[j]`` used.
    """

    text: str
    tree: ast.expr
    names: frozenset[str]
    indexed: frozenset[tuple[str, int]]

    def to_sympy(self, symbols: Mapping[str, Any]) -> Any:
        """The expression in sympy; ``symbols`` maps names and ``"x1[2]"`` keys to sympy objects."""
        return _fold(self.tree, _SympyBackend(symbols))

    def to_casadi(self, symbols: Mapping[str, Any]) -> Any:
        """The expression in CasADi; ``symbols`` maps names and ``"x1[2]"`` keys to SX/MX."""
        return _fold(self.tree, _CasadiBackend(symbols))

    def __str__(self) -> str:
        return self.text


RESERVED = frozenset({"t", "pi"})
"""Names no variable may take: the time and the constant pi."""


def is_variable_name(text: object) -> bool:
    """Whether ``text`` may name a state, an input or a parameter: an ASCII identifier that is
    not a Python keyword, ``t`` or ``pi``.

    ASCII only: Python reads identifiers in NFKC form, so a fullwidth ``ｘ`` or a mathematical
    ``𝑥`` would silently be the same name as ``x``.
    """
    return (
        isinstance(text, str)
        and text.isascii()
        and text.isidentifier()
        and not keyword.iskeyword(text)
        and text not in RESERVED
    )


def _refuse_non_ascii(text: str) -> None:
    """Expressions are ASCII: a look-alike letter (``ｘ``, ``𝑥``, a Greek or Cyrillic letter) is
    refused, never read as the ASCII letter Python's NFKC normalisation makes of it."""
    for position, char in enumerate(text):
        if not char.isascii():
            name = unicodedata.name(char, f"U+{ord(char):04X}")
            raise ExpressionError(
                f"character {position + 1} is not ASCII ({name}) in {text[:60]!r}: expressions "
                "use ASCII letters, digits and operators",
                token=char,
            )


def parse_expression(
    text: str,
    allowed: Mapping[str, Any] | frozenset[str] | set[str] | tuple[str, ...],
    *,
    indexable: frozenset[str] | set[str] | tuple[str, ...] = (),
    max_index: int | None = None,
) -> Expression:
    """Parse and check one expression string.

    Parameters
    ----------
    text : str
        The expression, e.g. ``"-x1 + sin(x2)"``.
    allowed : collection of str
        Names the expression may use besides the functions and ``pi``.
    indexable : collection of str
        Names that may appear as ``name[j]`` (a neighbour's variable).
    max_index : int, optional
        ``j`` must satisfy ``0 <= j < max_index``.

    Raises
    ------
    ExpressionError
        When the text is not in the grammar; ``token`` holds the offending construct.

    Examples
    --------
    >>> e = parse_expression("-x + 2*sin(x)", {"x"})
    >>> sorted(e.names)
    ['x']
    """
    if not isinstance(text, str):
        raise ExpressionError(f"expected an expression string, got {type(text).__name__}")
    bounds = limits.current()
    if len(text) > bounds.expression_length:
        raise ExpressionError(
            f"expression longer than the limit expression_length = {bounds.expression_length} "
            "characters",
            token=text[:20],
        )
    if not text.strip():
        raise ExpressionError("empty expression", token="")
    _refuse_non_ascii(text)
    try:
        tree = ast.parse(text.strip(), mode="eval").body
    except SyntaxError as exc:
        raise ExpressionError(f"not an expression: {exc.msg} in {text[:60]!r}", token=text) from exc
    except (RecursionError, MemoryError) as exc:  # CPython's parser stack, e.g. 9,999 `-`
        raise ExpressionError("expression nested too deeply", token=text[:20]) from exc
    checker = _Checker(frozenset(allowed), frozenset(indexable), max_index)
    checker.max_depth = bounds.expression_depth
    checker.check(tree, 0)
    terms, degree = expanded_size(tree, checker.exponents)
    for name, value, what in [
        ("expression_degree", degree, "its degree"),
        ("expression_terms", terms, "the monomials of its expansion"),
    ]:
        bound = getattr(bounds, name)
        if value > bound:
            raise ExpressionError(
                f"{what} ({value:,}): above the limit {name} = {bound:,} in {text[:60]!r} "
                f"(raise it with --limit {name}=VALUE)",
                token=text[:60],
            )
    return Expression(
        text=text, tree=tree, names=frozenset(checker.names), indexed=frozenset(checker.indexed)
    )


class _Checker:
    """Walks a tree, rejecting every node outside the whitelist."""

    def __init__(self, allowed: frozenset[str], indexable: frozenset[str], max_index: int | None):
        self.allowed = allowed
        self.indexable = indexable
        self.max_index = max_index
        self.names: set[str] = set()
        self.indexed: set[tuple[str, int]] = set()
        self.exponents: dict[int, float] = {}

    max_depth: int = MAX_DEPTH

    def reject(self, node: ast.AST, why: str) -> ExpressionError:
        token = _describe(node)
        token = token if len(token) <= 60 else token[:57] + "..."
        return ExpressionError(f"{why}: {token!r}", token=token)

    def check(self, node: ast.AST, depth: int) -> float | None:
        """Check ``node``; return its value when it is a constant sub-expression, else None.

        Constant sub-expressions are evaluated in floating point as they are checked, so that
        an overflow, a non-finite or non-real value, a magnitude above :data:`MAX_CONSTANT` or
        a division by a constant zero is refused here, with the user's text.
        """
        if depth > self.max_depth:
            raise self.reject(node, f"expression nested deeper than {self.max_depth}")
        if isinstance(node, ast.Constant):
            literal = node.value
            if isinstance(literal, bool) or not isinstance(literal, (int, float)):
                raise self.reject(node, "only numbers are allowed as literals")
            return self.constant(node, lambda: float(literal))
        if isinstance(node, ast.Name):
            if node.id in CONSTANTS:
                return CONSTANTS[node.id]
            if node.id not in self.allowed:
                known = ", ".join(sorted(self.allowed)) or "none"
                raise self.reject(node, f"unknown name (known: {known})")
            self.names.add(node.id)
            return None
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            left = self.check(node.left, depth + 1)
            right = self.check(node.right, depth + 1)
            if isinstance(node.op, ast.Pow):
                self._check_exponent(node, right)
            if isinstance(node.op, ast.Div) and right == 0.0:
                raise self.reject(node, "division by a constant zero")
            if left is None or right is None:
                return None
            return self.constant(node, lambda: _ARITHMETIC[type(node.op)](left, right))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
            value = self.check(node.operand, depth + 1)
            return None if value is None else (-value if isinstance(node.op, ast.USub) else value)
        if isinstance(node, ast.Call):
            return self._check_call(node, depth)
        if isinstance(node, ast.Subscript):
            self._check_subscript(node)
            return None
        raise self.reject(node, f"{type(node).__name__} is not allowed in an expression")

    def constant(self, node: ast.AST, evaluate: Callable[[], Any]) -> float:
        """The value of a constant sub-expression, refused unless a real number of bounded
        magnitude."""
        try:
            value = evaluate()
        except (OverflowError, ValueError, ZeroDivisionError) as exc:
            raise self.reject(node, f"constant sub-expression cannot be evaluated ({exc})") from exc
        if isinstance(value, complex):
            raise self.reject(node, "constant sub-expression is not a real number")
        if not math.isfinite(value) or abs(value) > MAX_CONSTANT:
            raise self.reject(
                node, f"constant sub-expression is not finite or above {MAX_CONSTANT:g} in size"
            )
        return float(value)

    def _check_call(self, node: ast.Call, depth: int) -> float | None:
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            raise self.reject(node.func, f"only the functions {', '.join(FUNCTIONS)} may be called")
        if node.keywords or len(node.args) != 1 or isinstance(node.args[0], ast.Starred):
            raise self.reject(node, f"{node.func.id} takes exactly one argument")
        value = self.check(node.args[0], depth + 1)
        if value is None:
            return None
        function = _MATH[node.func.id]
        return self.constant(node, lambda: function(value))

    def _check_subscript(self, node: ast.Subscript) -> None:
        base, index = node.value, node.slice
        if not isinstance(base, ast.Name) or base.id not in self.indexable:
            allowed = ", ".join(sorted(self.indexable)) or "none here"
            raise self.reject(
                node, f"only neighbour variables may be indexed (indexable: {allowed})"
            )
        if not (
            isinstance(index, ast.Constant)
            and isinstance(index.value, int)
            and not isinstance(index.value, bool)
        ):
            raise self.reject(node, "a neighbour index must be an integer literal")
        j = index.value
        if j < 0 or (self.max_index is not None and j >= self.max_index):
            bound = f"0..{self.max_index - 1}" if self.max_index is not None else ">= 0"
            raise self.reject(node, f"neighbour index out of range ({bound})")
        self.indexed.add((base.id, j))

    def _check_exponent(self, node: ast.BinOp, value: float | None) -> None:
        """A constant exponent (a literal or a folded sub-expression such as ``999*999``) is
        bounded by :data:`MAX_EXPONENT` and kept for the size of the expansion."""
        exponent = node.right
        if value is not None:
            if abs(value) > MAX_EXPONENT:
                raise self.reject(node, f"constant exponents are limited to |p| <= {MAX_EXPONENT}")
            self.exponents[id(node)] = value
        if isinstance(exponent, ast.BinOp) and isinstance(exponent.op, ast.Pow):
            raise self.reject(node, "nested powers a**b**c are not allowed; use parentheses")


class _Backend:
    """The operations a checked tree folds into; numbers and names differ per backend."""

    def __init__(self, symbols: Mapping[str, Any]) -> None:
        self.symbols = symbols

    def number(self, value: float | int) -> Any:
        raise NotImplementedError

    def function(self, name: str) -> Callable[[Any], Any]:
        """The backend's function of that name (one of :data:`FUNCTIONS`)."""
        raise NotImplementedError

    def name(self, key: str) -> Any:
        if key in CONSTANTS:
            return self.constant(key)
        try:
            return self.symbols[key]
        except KeyError:
            raise ExpressionError(f"no value was given for {key!r}", token=key) from None

    def constant(self, key: str) -> Any:
        return self.number(CONSTANTS[key])


class _SympyBackend(_Backend):
    """sympy, imported on first use (the command line starts without it)."""

    def function(self, name: str) -> Callable[[Any], Any]:
        import sympy

        return cast(Callable[[Any], Any], getattr(sympy, {"abs": "Abs"}.get(name, name)))

    def number(self, value: float | int) -> Any:
        import sympy

        return sympy.Integer(value) if isinstance(value, int) else sympy.Float(value)

    def constant(self, key: str) -> Any:
        import sympy

        return sympy.pi


class _CasadiBackend(_Backend):
    def function(self, name: str) -> Callable[[Any], Any]:
        import casadi as ca

        return cast(Callable[[Any], Any], getattr(ca, {"abs": "fabs"}.get(name, name)))

    def number(self, value: float | int) -> Any:
        import casadi as ca

        return ca.DM(float(value))


def _fold(node: ast.AST, backend: _Backend) -> Any:
    """Evaluate a checked tree with the backend's operations."""
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
        return backend.number(node.value)
    if isinstance(node, ast.Name):
        return backend.name(node.id)
    if (
        isinstance(node, ast.Subscript)
        and isinstance(node.value, ast.Name)
        and isinstance(node.slice, ast.Constant)
        and isinstance(node.slice.value, int)
    ):
        return backend.name(f"{node.value.id}[{node.slice.value}]")
    if isinstance(node, ast.UnaryOp):
        operand = _fold(node.operand, backend)
        return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.BinOp):
        left, right = _fold(node.left, backend), _fold(node.right, backend)
        if isinstance(node.op, ast.Add):
            return left + right
        if isinstance(node.op, ast.Sub):
            return left - right
        if isinstance(node.op, ast.Mult):
            return left * right
        if isinstance(node.op, ast.Div):
            return left / right
        return left**right
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
        return backend.function(node.func.id)(_fold(node.args[0], backend))
    raise ExpressionError(f"unchecked node {_describe(node)!r}")  # pragma: no cover
