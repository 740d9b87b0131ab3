"""A leader with dynamics ``x_0' = f_0(x_0)`` (beyond the report's static leader).

The report's leader is a fixed point or a given trajectory x_0(t).  A :class:`LeaderModel` is
an autonomous system the agents synchronise to (an oscillator, a ramp): policy iteration,
collocation and the optimality report carry its state in the network state and judge the
agents in tracking-error coordinates x_i - x_0.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from optcoord.errors import DimensionError, ExpressionError
from optcoord.model.dimensions import NamedState
from optcoord.model.expressions import Expression, parse_expression

if TYPE_CHECKING:
    import casadi as ca
    import sympy

__all__ = ["LeaderModel"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LeaderModel(NamedState):
    """``x_0' = f_0(x_0)`` from ``initial``.

    Attributes
    ----------
    state : tuple of str
        Names of the leader's states (in ``f``).
    f : tuple of Expression
    initial : (n,) ndarray
        x_0(0).
    params : mapping of str to float
    """

    state: tuple[str, ...]
    f: tuple[Expression, ...]
    initial: FloatArray
    params: Mapping[str, float] = field(default_factory=dict)

    @classmethod
    def from_strings(
        cls,
        state: Sequence[str],
        f: Sequence[str],
        initial: Sequence[float],
        *,
        params: Mapping[str, float] | None = None,
    ) -> LeaderModel:
        """Parse ``f`` (one expression per state in the state names and params).

        Raises
        ------
        DimensionError
            When ``f`` or ``initial`` does not have one entry per state, or ``initial`` is not
            finite.
        ExpressionError
            For a name used twice or an expression outside the grammar (key ``f[i]``).
        """
        names = list(state) + list(params or {})
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ExpressionError(f"state: name {repeated[0]!r} is used twice", token=repeated[0])
        if not state or len(f) != len(state):
            raise DimensionError(f"f: expected {len(state)} expressions (one per state)")
        x0 = np.asarray(initial, dtype=np.float64).ravel()
        if x0.shape != (len(state),) or not np.all(np.isfinite(x0)):
            raise DimensionError(f"initial: expected {len(state)} finite numbers")
        allowed = frozenset(state) | frozenset(params or {})
        exprs = []
        for i, text in enumerate(f):
            try:
                exprs.append(parse_expression(text, allowed))
            except ExpressionError as exc:
                raise ExpressionError(f"f[{i}]: {exc}", token=exc.token) from exc
        return cls(tuple(state), tuple(exprs), x0, dict(params or {}))

    def casadi_function(self) -> ca.Function:
        """``x_0 -> f_0(x_0)``."""
        return self._casadi

    @cached_property
    def _casadi(self) -> ca.Function:
        import casadi as ca

        x = ca.SX.sym("x0", self.n_states)
        table: dict[str, Any] = {s: x[i] for i, s in enumerate(self.state)}
        table.update({k: ca.DM(v) for k, v in self.params.items()})
        return ca.Function("f0", [x], [ca.vertcat(*[e.to_casadi(table) for e in self.f])])

    def sympy_model(self) -> tuple[sympy.Matrix, sympy.Matrix]:
        """``(x_0, f_0(x_0))`` as sympy column matrices."""
        import sympy

        x = sympy.Matrix([sympy.Symbol(s, real=True) for s in self.state])
        table: dict[str, Any] = {s: x[i] for i, s in enumerate(self.state)}
        table.update({k: sympy.Float(v) for k, v in self.params.items()})
        return x, sympy.Matrix([e.to_sympy(table) for e in self.f])

    def linear_matrix(self) -> FloatArray | None:
        """A_0 when f_0(x_0) = A_0 x_0 exactly (checked by sympy), else None."""
        import sympy

        x, f = self.sympy_model()
        jac = f.jacobian(x)
        if jac.free_symbols or any(sympy.simplify(e) != 0 for e in f - jac * x):
            return None
        return np.array(jac.evalf(), dtype=np.float64)
