"""Value-function bases over an agent's neighbourhood (report (34)): V_i = Phi_i(xbar_i)^T theta_i.

xbar_i stacks agent i's state and those of its neighbours N_i (and, when agent i is pinned to a
leader, the difference to the leader's state).  Every basis is built from sympy expressions in
named variables, so that it can be written out (``pi.json``), cross-checked by sympy, and
compiled to CasADi with exact gradients.

Names (:data:`~optcoord.optimal.names.BASES`):

* ``report``: the report's single node, ``sum_{j in N_i} |x_i - x_j|^2`` (plus
  ``b_i0 |x_i - x_0|^2`` when pinned) - for the ring of Sec. 5.1.3 exactly (x_1 - x_2)^2;
* ``quadratic``: every monomial of degree 2 in the differences ``x_i - x_j`` (j in N_i) and
  ``x_i - x_0``;
* ``quadratic_full``: every monomial of degree 2 in the neighbourhood states themselves;
* ``polynomial``: every even-degree monomial of degree 2..``degree`` in the differences;
* ``rbf``: the ``quadratic`` terms plus Gaussian radial basis functions of the differences d,
  ``exp(-|d - c|^2 / (2 w^2)) - exp(-|c|^2 / (2 w^2))`` (shifted so that V vanishes at
  consensus, the boundary condition of (29)), centres c on the grid {-w, 0, w}^dim(d) without
  the origin, w = ``width``.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import sympy

from optcoord.errors import DimensionError

__all__ = ["BASES", "GAME_BASES", "Basis", "game_basis", "make_basis"]

from optcoord.optimal.names import BASES, GAME_BASES


@dataclass(frozen=True)
class Basis:
    """A value basis of one agent.

    Attributes
    ----------
    agent : int
    variables : tuple of (name, agent index, state index)
        The symbols the expressions use; agent index -1 is the leader (a constant x_0).
    expressions : tuple of sympy.Expr
        The basis functions phi_k.
    name : str
    n_states : int
        State dimension n of every agent.
    """

    agent: int
    variables: tuple[tuple[str, int, int], ...]
    expressions: tuple[sympy.Expr, ...]
    name: str
    n_states: int

    @property
    def size(self) -> int:
        """Number of basis functions l_i."""
        return len(self.expressions)

    def symbols(self) -> list[sympy.Symbol]:
        """The sympy symbols, in the order of ``variables``."""
        return [sympy.Symbol(v[0], real=True) for v in self.variables]

    def strings(self) -> list[str]:
        """The basis functions as sympy-parsable strings (the pi.json contract)."""
        return [sympy.sstr(e) for e in self.expressions]

    def casadi(self, network_state: ca.SX, leader: Any = None) -> ca.SX:
        """Phi as a CasADi column in the stacked network state X = (x_0, ..., x_{N-1}).

        ``network_state`` is (N n) x 1 (or longer, with the leader's state at its end);
        ``leader`` the leader's state: a constant array, or the SX block of a moving leader.
        """
        n = self.n_states
        table: dict[sympy.Symbol, Any] = {}
        for name, a, k in self.variables:
            if a >= 0:
                table[sympy.Symbol(name, real=True)] = network_state[a * n + k]
            elif leader is None:
                raise DimensionError("basis: a leader variable needs the leader's state")
            else:
                value = leader[k]
                table[sympy.Symbol(name, real=True)] = (
                    value if isinstance(value, (ca.SX, ca.MX)) else ca.DM(float(value))
                )
        return ca.vertcat(*[_to_casadi(e, table) for e in self.expressions])


def _to_casadi(expr: sympy.Expr, table: dict[sympy.Symbol, Any]) -> Any:
    """A sympy expression in CasADi (Add, Mul, Pow, exp, symbols, numbers)."""
    if expr.is_Symbol:
        return table[expr]
    if expr.is_Number:
        return ca.DM(float(expr))
    args = [_to_casadi(a, table) for a in expr.args]
    if expr.is_Add:
        out = args[0]
        for a in args[1:]:
            out = out + a
        return out
    if expr.is_Mul:
        out = args[0]
        for a in args[1:]:
            out = out * a
        return out
    if expr.is_Pow:
        return args[0] ** args[1]
    if isinstance(expr, sympy.exp):
        return ca.exp(args[0])
    raise DimensionError(f"basis: cannot compile {expr} to CasADi")


def make_basis(
    name: str,
    agent: int,
    neighbours: Sequence[int],
    n_states: int,
    *,
    pinned: float = 0.0,
    degree: int = 4,
    width: float = 1.0,
    leader: bool | None = None,
) -> Basis:
    """Build the named basis for ``agent`` with ``neighbours`` (agent indices, excluding itself).

    Parameters
    ----------
    pinned : float
        ``b_i0``; > 0 adds the difference to the leader (the ``report`` basis weighs it by
        ``b_i0``).
    degree : int
        Highest (even) degree of ``polynomial``.
    width : float
        Width and grid spacing of the ``rbf`` centres.
    leader : bool, optional
        Whether the difference to the leader is a variable (default: ``pinned > 0``).  In a
        network with a leader every agent's value depends on it, pinned or not: the others
        are drawn to the leader and the agent pays for its differences to them.
    """
    if name not in BASES:
        raise ValueError(f"basis: unknown {name!r}; known: {', '.join(BASES)}")
    if degree < 2 or degree % 2:
        raise ValueError(f"degree: expected an even number >= 2, got {degree}")
    if not width > 0:
        raise ValueError(f"width: expected a number > 0, got {width}")
    others = [int(j) for j in neighbours if j != agent]
    variables = [(f"x{a}_{k}", a, k) for a in [agent, *others] for k in range(n_states)]
    led = pinned > 0 if leader is None else leader
    if led:
        variables += [(f"l_{k}", -1, k) for k in range(n_states)]
    sym = {v[0]: sympy.Symbol(v[0], real=True) for v in variables}
    own = [sym[f"x{agent}_{k}"] for k in range(n_states)]
    diffs = [own[k] - sym[f"x{j}_{k}"] for j in others for k in range(n_states)]
    if led:
        diffs += [own[k] - sym[f"l_{k}"] for k in range(n_states)]
    if name == "report":
        node = sum((own[k] - sym[f"x{j}_{k}"]) ** 2 for j in others for k in range(n_states))
        if pinned > 0:
            node += pinned * sum((own[k] - sym[f"l_{k}"]) ** 2 for k in range(n_states))
        expressions = [node] if node != 0 else []
    elif name == "quadratic_full":
        states = [sym[v[0]] for v in variables if v[1] >= 0]
        expressions = _monomials(states, 2)
    elif name == "quadratic":
        expressions = _monomials(diffs, 2)
    elif name == "rbf":
        if len(diffs) > 4:
            raise DimensionError(
                f"basis 'rbf' of agent {agent}: {len(diffs)} differences would "
                "need 3^d centres; use quadratic or polynomial"
            )
        expressions = _monomials(diffs, 2)
        for centre in itertools.product((-width, 0.0, width), repeat=len(diffs)):
            if any(centre):
                dist = sum((d - c) ** 2 for d, c in zip(diffs, centre, strict=True))
                shift = sympy.exp(-sympy.Float(sum(c * c for c in centre)) / (2 * width**2))
                expressions.append(sympy.exp(-dist / (2 * width**2)) - shift)
    else:
        expressions = [m for d in range(2, degree + 1, 2) for m in _monomials(diffs, d)]
    if not expressions:
        raise DimensionError(
            f"basis {name!r} of agent {agent}: no functions (no neighbours and no leader)"
        )
    return Basis(
        agent=agent,
        variables=tuple(variables),
        expressions=tuple(expressions),
        name=name,
        n_states=n_states,
    )


def game_basis(name: str, player: int, state: Sequence[str], *, degree: int = 4) -> Basis:
    """A player's value basis over the game's whole state (in its state names): ``quadratic``
    (every degree-2 monomial) or ``polynomial`` (every even-degree monomial up to ``degree``)."""
    if name not in GAME_BASES:
        raise ValueError(
            f"basis: a game's players use one of {', '.join(GAME_BASES)}, got {name!r}"
        )
    if degree < 2 or degree % 2:
        raise ValueError(f"degree: expected an even number >= 2, got {degree}")
    variables = tuple((s, 0, k) for k, s in enumerate(state))
    symbols = [sympy.Symbol(s, real=True) for s in state]
    top = 2 if name == "quadratic" else degree
    expressions = [m for d in range(2, top + 1, 2) for m in _monomials(symbols, d)]
    return Basis(player, variables, tuple(expressions), name, len(state))


def _monomials(variables: Sequence[sympy.Expr], degree: int) -> list[sympy.Expr]:
    """All products of ``degree`` factors from ``variables`` (with repetition), unexpanded."""
    return [sympy.Mul(*c) for c in itertools.combinations_with_replacement(variables, degree)]
