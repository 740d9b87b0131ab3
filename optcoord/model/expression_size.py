"""How much work an expression can cause: its degree and the terms of its expansion.

A short string can stand for an enormous polynomial: ``(p+v+1)**1000`` is 14 characters and
expands to 501,501 monomials, and ``(x+1)**(999*999)`` to a million.  Learning multiplies
expressions by basis functions and expands the products (sympy), so an expression is bounded
by what expanding it costs, computed from its checked syntax tree without expanding anything:

* **degree** - the polynomial degree in its atoms (a name, or a call such as ``sin(x)``, counts
  as an atom of degree 1; constants have degree 0): sums take the larger degree, products add,
  ``a**p`` with a constant integer p multiplies by ``|p|``, a quotient takes the larger of its
  numerator's and denominator's degrees;
* **terms** - an upper bound on the monomials of its full expansion: sums add, products
  multiply, ``a**p`` with ``t`` terms in ``a`` and a constant integer p has at most
  ``C(|p| + t - 1, t - 1)`` (the monomials of degree ``|p|`` in t symbols; sympy expands a
  negative power's base too); a quotient counts its numerator's terms, and every
  sub-expression (a denominator, a function's argument) is bounded on its own.

The limits are ``expression_degree`` and ``expression_terms`` (:mod:`optcoord.limits`).

>>> import ast
>>> tree = ast.parse("(x + y + 1)**3", mode="eval").body
>>> expanded_size(tree, {id(tree): 3})  # the power's exponent, as the checker folds it
(10, 3)
"""

from __future__ import annotations

import ast
import math
from collections.abc import Mapping

__all__ = ["expanded_size"]

_CAP = 10**12
"""Counts saturate here: every limit is far below, and the arithmetic stays cheap."""


def expanded_size(node: ast.AST, exponents: Mapping[int, float]) -> tuple[int, int]:
    """``(terms, degree)`` of a checked expression tree, the larger over every sub-expression
    (see the module docstring).

    ``exponents`` maps ``id(node)`` of each power whose exponent is a constant to that
    exponent's value (the checker folds constant sub-expressions such as ``999*999``).
    """
    sizes = _Sizes(exponents)
    sizes.visit(node)
    return sizes.terms, sizes.degree


class _Sizes:
    """The walk: each node's own size, and the largest seen."""

    def __init__(self, exponents: Mapping[int, float]) -> None:
        self.exponents = exponents
        self.terms = 0
        self.degree = 0

    def visit(self, node: ast.AST) -> tuple[int, int]:
        terms, degree = self._own(node)
        terms, degree = min(terms, _CAP), min(degree, _CAP)
        self.terms, self.degree = max(self.terms, terms), max(self.degree, degree)
        return terms, degree

    def _own(self, node: ast.AST) -> tuple[int, int]:
        if isinstance(node, ast.Constant):
            return 1, 0
        if isinstance(node, ast.UnaryOp):
            return self.visit(node.operand)
        if isinstance(node, ast.Call):
            for argument in node.args:
                self.visit(argument)
            return 1, 1
        if not isinstance(node, ast.BinOp):  # a name or a neighbour's variable
            return 1, 1
        (lt, ld), (rt, rd) = self.visit(node.left), self.visit(node.right)
        if isinstance(node.op, (ast.Add, ast.Sub)):
            return lt + rt, max(ld, rd)
        if isinstance(node.op, ast.Mult):
            return lt * rt, ld + rd
        if isinstance(node.op, ast.Div):
            return lt, max(ld, rd)
        power = self.exponents.get(id(node))
        if power is None or power != int(power):  # no multinomial expansion: an atom
            return 1, 1
        p = abs(int(power))
        return (math.comb(p + lt - 1, p) if lt > 1 else 1), ld * p
