"""Shared-state nonzero-sum games (Vamvoudakis & Lewis, Automatica 2011).

One state x in R^n and M players, each with its input u_k in R^{m_k}::

    x' = f(x) + sum_k g_k(x) u_k,      J_k = int  x^T Q_k x + sum_j u_j^T R_kj u_j  dt,

with Q_k symmetric positive semidefinite, R_kk positive definite and R_kj (j != k) positive
semidefinite.  A problem file describes one with a ``[game]`` table (docs/problem-files.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from optcoord.model.dimensions import NamedState
from optcoord.model.expressions import Expression

if TYPE_CHECKING:
    import casadi as ca
    import sympy

__all__ = ["GameProblem", "Player"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Player:
    """One player of a shared-state game.

    Attributes
    ----------
    g : tuple of tuple of Expression
        Its input map g_k(x), n x m_k, in the game's state names and params.
    q : (n, n) ndarray
        Q_k.
    r : tuple of ndarray
        ``r[j]`` = R_kj (m_j x m_j): the weight of player j's input in this player's cost.
    policy : tuple of Expression or None
        An optional admissible initial policy (m_k expressions in the state names).
    multipliers : tuple of Expression
        For learning from a record when g_k depends on the state: functions h(x) whose
        products with the value's derivatives represent g_k^T dV/dx (as an agent's).
    """

    g: tuple[tuple[Expression, ...], ...]
    q: FloatArray
    r: tuple[FloatArray, ...]
    policy: tuple[Expression, ...] | None = None
    multipliers: tuple[Expression, ...] = ()

    @property
    def n_inputs(self) -> int:
        return len(self.g[0])


@dataclass(frozen=True)
class GameProblem(NamedState):
    """A ``[game]`` problem file, validated.

    Attributes
    ----------
    state : tuple of str
    f : tuple of Expression
    players : tuple of Player
    initial : (n,) ndarray or None
    params : mapping of str to float
    source : str
    """

    state: tuple[str, ...]
    f: tuple[Expression, ...]
    players: tuple[Player, ...]
    initial: FloatArray | None = None
    params: Mapping[str, float] = field(default_factory=dict)
    source: str = "<dict>"

    @property
    def n_players(self) -> int:
        return len(self.players)

    def casadi_functions(self) -> tuple[ca.Function, tuple[ca.Function, ...]]:
        """``f(x)`` and every player's ``g_k(x)`` as CasADi Functions (built once)."""
        return self._casadi

    @cached_property
    def _casadi(self) -> tuple[ca.Function, tuple[ca.Function, ...]]:
        import casadi as ca

        x = ca.SX.sym("x", self.n_states)
        table = self._table(x, ca.DM)
        f = ca.Function("f", [x], [ca.vertcat(*[e.to_casadi(table) for e in self.f])])
        gs = tuple(
            ca.Function(
                f"g{k}",
                [x],
                [ca.vertcat(*[ca.horzcat(*[e.to_casadi(table) for e in row]) for row in p.g])],
            )
            for k, p in enumerate(self.players)
        )
        return f, gs

    def sympy_model(self) -> tuple[sympy.Matrix, sympy.Matrix, list[sympy.Matrix]]:
        """``(x, f(x), [g_k(x)])`` as sympy matrices."""
        import sympy

        x = sympy.Matrix([sympy.Symbol(s, real=True) for s in self.state])
        table = self._table(x, sympy.Float)
        f = sympy.Matrix([e.to_sympy(table) for e in self.f])
        gs = [sympy.Matrix([[e.to_sympy(table) for e in row] for row in p.g]) for p in self.players]
        return x, f, gs

    def _table(self, x: Any, number: Any) -> dict[str, Any]:
        table: dict[str, Any] = {s: x[i] for i, s in enumerate(self.state)}
        table.update({k: number(v) for k, v in self.params.items()})
        return table
