"""Typed readers of problem-file values: every rule checked with the key path in the message.

:class:`ValueReader` is the base of the problem-file reader (:mod:`optcoord.io.problem_file`):
numbers, integers, booleans, nested arrays of a shape, tables of known keys, expression
strings (through :mod:`optcoord.model.expressions`, nothing executed), names and weight
matrices.  Each failure is a :class:`~optcoord.errors.SpecError` naming the file and the key.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from optcoord import limits
from optcoord.errors import ExpressionError, LimitError, SpecError, did_you_mean
from optcoord.model.expressions import Expression, parse_expression

__all__ = ["ValueReader", "kind"]

FloatArray = NDArray[np.float64]


class ValueReader:
    """Reads the values of one file (``source``), with ``schema`` the allowed keys per table."""

    def __init__(self, source: str, schema: Mapping[str, frozenset[str]]) -> None:
        self.source = source
        self.schema = schema

    def fail(self, key: str, expected: str) -> SpecError:
        return SpecError(self.source, key, expected)

    def table(self, value: Any, key: str, schema: str) -> Mapping[str, Any]:
        """A table whose keys are all in ``self.schema[schema]``."""
        if not isinstance(value, Mapping):
            raise self.fail(key or "(top level)", f"expected a table, got {kind(value)}")
        unknown = sorted(set(value) - self.schema[schema])
        if unknown:
            prefix = f"{key}." if key else ""
            allowed = sorted(self.schema[schema])
            hint = did_you_mean(unknown[0], allowed)
            raise self.fail(
                f"{prefix}{unknown[0]}", f"unknown key ({hint}allowed here: {', '.join(allowed)})"
            )
        return value

    def square(self, value: Any, key: str, n: int, *, first: bool = False) -> None:
        """Check that ``value`` is a list of n rows of n entries; a wrong row is named by its
        index, and the message says where n comes from (``first``: this matrix's own number
        of rows; else the first matrix, which sets the number of agents)."""
        if not isinstance(value, list):
            raise self.fail(key, f"expected an N x N matrix (a list of rows), got {kind(value)}")
        why = (
            f"a square matrix: {n} rows, so {n} entries in each"
            if first
            else f"every matrix is {n} x {n}: the network's first matrix sets N = {n} agents"
        )
        if len(value) != n:
            raise self.fail(key, f"expected {n} rows ({why}), got {len(value)}")
        for i, row in enumerate(value):
            if not isinstance(row, list):
                raise self.fail(f"{key}[{i}]", f"expected a row (a list), got {kind(row)}")
            if len(row) != n:
                raise self.fail(f"{key}[{i}]", f"expected {n} entries ({why}), got {len(row)}")

    def number(
        self, value: Any, key: str, *, minimum: float | None = None, strict: bool = False
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(key, f"expected a number, got {kind(value)}")
        try:
            x = float(value)
        except OverflowError:  # an integer of hundreds of digits
            raise self.fail(
                key, "expected a finite number, got an integer too large for a float"
            ) from None
        if not np.isfinite(x):
            raise self.fail(key, f"expected a finite number, got {x}")
        if minimum is not None and (x < minimum or (strict and x == minimum)):
            raise self.fail(
                key, f"expected a number {'>' if strict else '>='} {minimum:g}, got {x:g}"
            )
        return x

    def integer(self, value: Any, key: str, *, minimum: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.fail(key, f"expected an integer >= {minimum}, got {_short(value)}")
        return value

    def within(self, limit: str, value: float, key: str, what: str) -> None:
        """Refuse ``value`` above the resource limit ``limit`` (:mod:`optcoord.limits`)."""
        try:
            limits.require(limit, value, what)
        except LimitError as exc:
            raise self.fail(key, str(exc)) from None

    def boolean(self, value: Any, key: str) -> bool:
        if not isinstance(value, bool):
            raise self.fail(key, f"expected true or false, got {kind(value)}")
        return value

    def array(self, value: Any, key: str, shape: Sequence[int | None]) -> FloatArray:
        """A nested list of finite numbers of the given shape (None: any length)."""

        def walk(v: Any, k: str, depth: int) -> list[Any]:
            want = shape[depth]
            if not isinstance(v, list):
                raise self.fail(k, f"expected a list{_len_text(want)}, got {kind(v)}")
            if want is not None and len(v) != want:
                raise self.fail(k, f"expected a list{_len_text(want)}, got {len(v)} entries")
            if depth == len(shape) - 1:
                return [self.number(x, f"{k}[{i}]") for i, x in enumerate(v)]
            return [walk(x, f"{k}[{i}]", depth + 1) for i, x in enumerate(v)]

        rows = walk(value, key, 0)
        arr = np.asarray(rows, dtype=np.float64)
        if arr.ndim != len(shape):  # ragged nested lists of unspecified length
            raise self.fail(key, "expected rows of equal length")
        return arr

    def expression(
        self,
        text: Any,
        key: str,
        allowed: frozenset[str],
        *,
        indexable: frozenset[str] = frozenset(),
        max_index: int | None = None,
    ) -> Expression:
        if not isinstance(text, str):
            raise self.fail(key, f"expected an expression string, got {kind(text)}")
        try:
            return parse_expression(text, allowed, indexable=indexable, max_index=max_index)
        except ExpressionError as exc:
            raise self.fail(key, str(exc)) from exc

    def names(self, value: Any, key: str) -> list[str]:
        if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
            raise self.fail(key, "expected a non-empty list of variable names")
        return list(value)

    def strings(self, value: Any, key: str, length: int) -> list[str]:
        if not isinstance(value, list) or len(value) != length:
            raise self.fail(key, f"expected a list of {length} expression strings")
        for i, v in enumerate(value):
            if not isinstance(v, str):
                raise self.fail(f"{key}[{i}]", f"expected an expression string, got {kind(v)}")
        return list(value)

    def weight(self, value: Any, key: str, size: int, *, definite: bool) -> FloatArray:
        mat = (
            self.number(value, key) * np.eye(size)
            if not isinstance(value, list)
            else self.array(value, key, [size, size])
        )
        if not np.allclose(mat, mat.T, rtol=0, atol=1e-12 * max(1.0, np.abs(mat).max())):
            raise self.fail(key, "expected a symmetric matrix")
        smallest = float(np.linalg.eigvalsh(mat).min())
        if (definite and smallest <= 0) or (not definite and smallest < 0):
            kind = "positive definite" if definite else "positive semidefinite"
            raise self.fail(key, f"expected a {kind} weight, smallest eigenvalue {smallest:g}")
        return mat

    def input_weights(self, value: Any, key: str, m_of: Sequence[int]) -> tuple[FloatArray, ...]:
        """R_i per agent: one weight for all, or a list with one per agent."""
        return self.agent_weights(value, key, m_of, definite=True)

    def agent_weights(
        self, value: Any, key: str, sizes: Sequence[int], *, definite: bool
    ) -> tuple[FloatArray, ...]:
        """One weight per agent: one number or matrix for all, or a list with one per agent."""
        per_agent = (
            isinstance(value, list)
            and len(value) > 0
            and (not isinstance(value[0], list) or (value[0] and isinstance(value[0][0], list)))
        )
        if per_agent:
            if len(value) != len(sizes):
                raise self.fail(
                    key, f"expected one weight per agent ({len(sizes)}), got {len(value)}"
                )
            return tuple(
                self.weight(v, f"{key}[{i}]", m, definite=definite)
                for i, (v, m) in enumerate(zip(value, sizes, strict=True))
            )
        return tuple(self.weight(value, key, m, definite=definite) for m in sizes)


def kind(value: Any) -> str:
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, (int, float)):
        return f"the number {_short(value)}"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, Mapping):
        return "a table"
    return type(value).__name__


def _short(value: Any) -> str:
    """``repr(value)``, cut to 40 characters (an integer of thousands of digits has no repr)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        return f"an integer of about {int(value.bit_length() * 0.30103)} digits"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _len_text(n: int | None) -> str:
    return "" if n is None else f" of {n}"
