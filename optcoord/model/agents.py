"""Agent models ``x_i' = f_i(x_i) + g_i(x_i) u_i`` (report (20)), from presets or expressions.

An :class:`AgentModel` keeps its right-hand side as checked expression strings (see
:mod:`optcoord.model.expressions`) and builds the CasADi and sympy forms from them on request, so a
model read from a problem file and a preset are the same kind of object.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from optcoord.errors import DimensionError, ExpressionError
from optcoord.model.dimensions import NamedInputs
from optcoord.model.expressions import Expression, is_variable_name, parse_expression

if TYPE_CHECKING:
    import casadi as ca
    import sympy

__all__ = ["PRESETS", "AgentModel", "DiscreteAgentModel", "preset"]

_PRESET_TABLE: dict[str, dict[str, Any]] = {
    # x' = u
    "single_integrator": {"state": ["x"], "input": ["u"], "f": ["0"], "g": [["1"]]},
    # x' = a x + u, the agents of report Sec. 5.3 (a from params, default 0)
    "scalar_linear": {
        "state": ["x"],
        "input": ["u"],
        "f": ["a*x"],
        "g": [["1"]],
        "params": {"a": 0.0},
    },
    # report Sec. 5.1.3, agents 1-3
    "report_nonlinear_1": {"state": ["x"], "input": ["u"], "f": ["-x + sin(x)"], "g": [["1"]]},
    "report_nonlinear_2": {"state": ["x"], "input": ["u"], "f": ["-x - sin(x)"], "g": [["1"]]},
    "report_nonlinear_3": {"state": ["x"], "input": ["u"], "f": ["0"], "g": [["1"]]},
    # unicycle (report (53)): state (x, y, theta), input (v, omega)
    "unicycle": {
        "state": ["x", "y", "theta"],
        "input": ["v", "omega"],
        "f": ["0", "0", "0"],
        "g": [["cos(theta)", "0"], ["sin(theta)", "0"], ["0", "1"]],
    },
}

PRESETS = tuple(sorted(_PRESET_TABLE))
"""Names of the built-in agent models."""


@dataclass(frozen=True)
class AgentModel(NamedInputs):
    """One agent ``x' = f(x) + g(x) u`` with ``x`` in R^n and ``u`` in R^m.

    Attributes
    ----------
    state, inputs : tuple of str
        Names of the n state and m input variables.
    f : tuple of n Expression
    g : tuple of n tuples of m Expression
    params : mapping of str to float
        Named constants the expressions may use.
    name : str
        Preset name, ``"custom"``, or ``"unknown"`` for an agent whose dynamics are not given
        (:meth:`unknown`): only learning from a record uses one.
    """

    state: tuple[str, ...]
    inputs: tuple[str, ...]
    f: tuple[Expression, ...]
    g: tuple[tuple[Expression, ...], ...]
    params: Mapping[str, float] = field(default_factory=dict)
    name: str = "custom"

    @classmethod
    def unknown(
        cls,
        state: Sequence[str],
        inputs: Sequence[str],
        *,
        params: Mapping[str, float] | None = None,
    ) -> AgentModel:
        """An agent of unknown dynamics: its state and input names only (``model =
        "unknown"`` in a problem file).  Its f and g cannot be asked for
        (:attr:`known` is False); off-policy learning from a record needs neither."""
        model = cls.from_strings(
            state, inputs, ["0"] * len(state), [["0"] * len(inputs)] * len(state), params=params
        )
        return cls(model.state, model.inputs, (), (), model.params, "unknown")

    @property
    def known(self) -> bool:
        """Whether f and g are given (False for :meth:`unknown`)."""
        return bool(self.f)

    def _require_known(self) -> None:
        if not self.known:
            raise DimensionError(
                'model: this agent\'s dynamics are unknown (model = "unknown"); only '
                "`optcoord pi --data` (learning from a record) works without f and g"
            )

    @classmethod
    def from_strings(
        cls,
        state: Sequence[str],
        inputs: Sequence[str],
        f: Sequence[str],
        g: Sequence[Sequence[str]],
        *,
        params: Mapping[str, float] | None = None,
        name: str = "custom",
    ) -> AgentModel:
        """Parse and check a model given as expression strings.

        Raises
        ------
        DimensionError
            When ``f`` is not of length n or ``g`` not n x m.
        ExpressionError
            When a name is repeated or an expression is outside the grammar; the message
            starts with the key (``f[1]``, ``g[0][1]``).
        """
        params = dict(params or {})
        names = list(state) + list(inputs) + list(params)
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ExpressionError(f"state: name {repeated[0]!r} is used twice", token=repeated[0])
        for n in names:
            if not is_variable_name(n):
                raise ExpressionError(f"state: {n!r} is not a usable variable name", token=n)
        n_x, n_u = len(state), len(inputs)
        if n_x == 0 or n_u == 0:
            raise DimensionError("state/input: an agent needs at least one state and one input")
        if len(f) != n_x:
            raise DimensionError(f"f: expected {n_x} expressions (one per state), got {len(f)}")
        if len(g) != n_x or any(len(row) != n_u for row in g):
            raise DimensionError(f"g: expected an {n_x} x {n_u} matrix of expressions")
        allowed_f = frozenset(state) | frozenset(params)
        return cls(
            state=tuple(state),
            inputs=tuple(inputs),
            f=tuple(_parse(text, allowed_f, f"f[{i}]") for i, text in enumerate(f)),
            g=tuple(
                tuple(_parse(text, allowed_f, f"g[{i}][{j}]") for j, text in enumerate(row))
                for i, row in enumerate(g)
            ),
            params=params,
            name=name,
        )

    @classmethod
    def linear(cls, a: Any, b: Any, *, name: str = "linear") -> AgentModel:
        """The linear agent ``x' = A x + B u`` (states ``x0..``, inputs ``u0..``)."""
        am = np.atleast_2d(np.asarray(a, dtype=np.float64))
        bm = np.atleast_2d(np.asarray(b, dtype=np.float64))
        n, m = bm.shape
        if am.shape != (n, n) or not (np.all(np.isfinite(am)) and np.all(np.isfinite(bm))):
            raise DimensionError(
                f"linear: expected finite A (n x n) and B (n x m), got {am.shape} and {bm.shape}"
            )
        state = [f"x{k}" for k in range(n)]
        f = [" + ".join(f"({float(am[i, j])!r})*x{j}" for j in range(n)) for i in range(n)]
        g = [[repr(float(bm[i, j])) for j in range(m)] for i in range(n)]
        return cls.from_strings(state, [f"u{k}" for k in range(m)], f, g, name=name)

    def sympy_model(self) -> tuple[sympy.Matrix, sympy.Matrix, sympy.Matrix, sympy.Matrix]:
        """``(x, u, f(x), g(x))`` as sympy matrices of shapes (n,1), (m,1), (n,1), (n,m)."""
        import sympy

        self._require_known()
        x = sympy.Matrix([sympy.Symbol(s, real=True) for s in self.state])
        u = sympy.Matrix([sympy.Symbol(s, real=True) for s in self.inputs])
        table: dict[str, Any] = {s: x[i] for i, s in enumerate(self.state)}
        table.update({k: sympy.Float(v) for k, v in self.params.items()})
        f = sympy.Matrix([e.to_sympy(table) for e in self.f])
        g = sympy.Matrix([[e.to_sympy(table) for e in row] for row in self.g])
        return x, u, f, g

    def casadi_functions(self) -> tuple[ca.Function, ca.Function]:
        """CasADi Functions ``f(x) -> (n,1)`` and ``g(x) -> (n,m)`` (built once, then cached)."""
        self._require_known()
        return self._casadi

    @cached_property
    def _casadi(self) -> tuple[ca.Function, ca.Function]:
        import casadi as ca

        x = ca.SX.sym("x", self.n_states)
        table: dict[str, Any] = {s: x[i] for i, s in enumerate(self.state)}
        table.update({k: ca.DM(v) for k, v in self.params.items()})
        f = ca.vertcat(*[e.to_casadi(table) for e in self.f])
        g = ca.vertcat(*[ca.horzcat(*[e.to_casadi(table) for e in row]) for row in self.g])
        return ca.Function("f", [x], [f], ["x"], ["f"]), ca.Function("g", [x], [g], ["x"], ["g"])

    def rhs(self, x: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Numerical ``f(x) + g(x) u`` for one state (n,) and input (m,)."""
        f_fun, g_fun = self.casadi_functions()
        return np.asarray(f_fun(x) + g_fun(x) @ u, dtype=np.float64).ravel()


def _parse(text: str, allowed: frozenset[str], key: str) -> Expression:
    try:
        return parse_expression(text, allowed)
    except ExpressionError as exc:
        raise ExpressionError(f"{key}: {exc}", token=exc.token) from exc


def preset(name: str, *, params: Mapping[str, float] | None = None) -> AgentModel:
    """A built-in agent model by name (one of :data:`PRESETS`).

    Parameters
    ----------
    name : str
        Preset name.
    params : mapping, optional
        Overrides of the preset's parameters (``scalar_linear`` has ``a``).
    """
    if name not in _PRESET_TABLE:
        raise ExpressionError(f"unknown preset {name!r}; known: {', '.join(PRESETS)}", token=name)
    entry = _PRESET_TABLE[name]
    merged = dict(entry.get("params", {}))
    unknown = sorted(set(params or {}) - set(merged))
    if unknown:
        known = ", ".join(sorted(merged)) or "none"
        raise ExpressionError(
            f"params: preset {name!r} has no parameter {unknown[0]!r} (parameters: {known})",
            token=unknown[0],
        )
    merged.update(params or {})
    return AgentModel.from_strings(
        entry["state"], entry["input"], entry["f"], entry["g"], params=merged, name=name
    )


@dataclass(frozen=True)
class DiscreteAgentModel(NamedInputs):
    """A discrete-time agent ``x(k+1) = f(x(k), u(k))`` (report (2), Sec. 5.2.1), not
    necessarily affine in u.  ``f`` may use the state and input names and ``params``."""

    state: tuple[str, ...]
    inputs: tuple[str, ...]
    f: tuple[Expression, ...]
    params: Mapping[str, float] = field(default_factory=dict)

    @classmethod
    def from_strings(
        cls,
        state: Sequence[str],
        inputs: Sequence[str],
        f: Sequence[str],
        *,
        params: Mapping[str, float] | None = None,
    ) -> DiscreteAgentModel:
        """Parse and check ``f`` (one expression per state)."""
        params = dict(params or {})
        if len(f) != len(state):
            raise DimensionError(f"f: expected {len(state)} expressions (one per state)")
        allowed = frozenset(state) | frozenset(inputs) | frozenset(params)
        return cls(
            tuple(state),
            tuple(inputs),
            tuple(_parse(t, allowed, f"f[{i}]") for i, t in enumerate(f)),
            params,
        )

    def casadi_step(self) -> ca.Function:
        """``(x, u) -> x(k+1)``."""
        import casadi as ca

        x, u = ca.SX.sym("x", self.n_states), ca.SX.sym("u", self.n_inputs)
        table: dict[str, Any] = {k: ca.DM(v) for k, v in self.params.items()}
        table.update({n: x[i] for i, n in enumerate(self.state)})
        table.update({n: u[i] for i, n in enumerate(self.inputs)})
        return ca.Function("step", [x, u], [ca.vertcat(*[e.to_casadi(table) for e in self.f])])
