"""The closed loop of value-gradient policies, derived by verify from plain data with sympy:
a network of report (22) (its cost forms, leader, leader dynamics) or a shared-state game.
:func:`verify.optimality.compare_iterates` prices policies with it; it imports nothing of
optcoord."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import sympy
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from verify.expressions import to_sympy
from verify.inputs import InvalidInput

__all__ = ["ClosedLoop"]

FloatArray = NDArray[np.float64]


class ClosedLoop:
    """The network of report (22) under value-gradient policies, derived from plain data.

    Parameters
    ----------
    problem : mapping
        ``agents`` (each ``state``, ``input``, ``f``, ``g``, optional ``params``), ``links``
        (N, N), ``q`` (N, N, n, n), ``r`` (N of (m, m)), ``pinning`` (N,), ``leader`` (n,),
        ``q_leader`` (n, n), and optionally ``form``, ``q_agent``, ``r_cross`` and
        ``leader_model`` (``state``, ``f``, ``params``: leader dynamics): the keys of
        :func:`optcoord.optimal.oracles.references.problem_data`.
    bases : sequence of mapping
        Per agent ``variables`` ([name, agent, state index]; agent -1: the leader) and
        ``functions`` (strings).
    """

    def __init__(self, problem: Mapping[str, Any], bases: Sequence[Mapping[str, Any]]) -> None:
        if "game" in problem:
            self._game(problem["game"], bases)
        else:
            self._network(problem, bases)

    def _game(self, game: Mapping[str, Any], bases: Sequence[Mapping[str, Any]]) -> None:
        """A shared-state game: x' = f + sum_k g_k u_k, u_k = -1/2 R_kk^{-1} g_k^T dV_k/dx,
        r_k = x^T Q_k x + sum_j u_j^T R_kj u_j (Vamvoudakis & Lewis 2011)."""
        players = list(game["players"])
        state = list(game["state"])
        self.n_agents, self.n_states = len(players), len(state)
        self.state_size = n = len(state)
        if len(bases) != self.n_agents:
            raise InvalidInput(f"bases: expected {self.n_agents}, got {len(bases)}")
        self.x = sympy.Matrix(n, 1, lambda k, _: sympy.Symbol(f"X_{k}", real=True))
        names = dict(game.get("params", {}))
        names.update({s: self.x[k] for k, s in enumerate(state)})
        f = sympy.Matrix([to_sympy(e, names, key="game.f") for e in game["f"]])
        gs = [
            sympy.Matrix(
                [[to_sympy(e, names, key=f"players[{k}].g") for e in row] for row in p["g"]]
            )
            for k, p in enumerate(players)
        ]
        values, grads = self._values_and_gradients(bases, sympy.zeros(n, 1))
        rs = [[sympy.Matrix(np.asarray(w, dtype=np.float64)) for w in p["r"]] for p in players]
        inputs = [
            -sympy.Rational(1, 2) * rs[k][k].inv() * gs[k].T * grads[k].T
            for k in range(self.n_agents)
        ]
        xdot = f + sum((g * u for g, u in zip(gs, inputs, strict=True)), sympy.zeros(n, 1))
        costs = []
        for k, p in enumerate(players):
            cost = (self.x.T * sympy.Matrix(np.asarray(p["q"], dtype=np.float64)) * self.x)[0, 0]
            for j, u in enumerate(inputs):
                cost += (u.T * rs[k][j] * u)[0, 0]
            costs.append(cost)
        self._compile(
            values,
            costs,
            [c + (g * xdot)[0, 0] for c, g in zip(costs, grads, strict=True)],
            list(xdot),
        )

    def _values_and_gradients(
        self, bases: Sequence[Mapping[str, Any]], leader: Any
    ) -> tuple[list[Any], list[Any]]:
        """V_i = phi_i^T W_i and dV_i/dX for every basis, with the weights as symbols."""
        self.sizes = [len(b["functions"]) for b in bases]
        self.theta = sympy.Matrix(
            sum(self.sizes), 1, lambda k, _: sympy.Symbol(f"W_{k}", real=True)
        )
        offsets = np.concatenate([[0], np.cumsum(self.sizes)]).astype(int)
        values, grads = [], []
        for i, basis in enumerate(bases):
            phi = self._basis(basis, leader, f"bases[{i}]")
            v = (phi.T * self.theta[int(offsets[i]) : int(offsets[i + 1]), 0])[0, 0]
            values.append(v)
            grads.append(sympy.Matrix([v]).jacobian(self.x))
        return values, grads

    def _compile(
        self, values: list[Any], costs: list[Any], hamiltonians: list[Any], xdot: list[Any]
    ) -> None:
        args = [list(self.x), list(self.theta)]
        self._flow = _vector(args, [*xdot, *costs])
        self._costs = _vector(args, costs)
        self._values = _vector(args, values)
        self._hamiltonians = _vector(args, hamiltonians)

    def _network(self, problem: Mapping[str, Any], bases: Sequence[Mapping[str, Any]]) -> None:
        agents = list(problem["agents"])
        self.n_agents = len(agents)
        self.n_states = len(agents[0]["state"])
        if len(bases) != self.n_agents:
            raise InvalidInput(f"bases: expected {self.n_agents}, got {len(bases)}")
        n, big_n = self.n_states, self.n_agents
        moving = problem.get("leader_model") is not None
        self.state_size = (big_n + int(moving)) * n
        self.x = sympy.Matrix(self.state_size, 1, lambda k, _: sympy.Symbol(f"X_{k}", real=True))
        start = np.asarray(problem["leader"], dtype=np.float64).reshape(n)
        # the leader: the last block of X with dynamics, else a constant
        leader = self.x[big_n * n :, 0] if moving else sympy.Matrix(start)
        values, grads = self._values_and_gradients(bases, leader)
        inputs, xdot = [], []
        weights_r = [sympy.Matrix(np.asarray(r, dtype=np.float64)) for r in problem["r"]]
        dyn = [self._agent(a, i, f"agents[{i}]") for i, a in enumerate(agents)]
        for i in range(big_n):
            grad_own = grads[i][:, i * n : (i + 1) * n].T
            inputs.append(-sympy.Rational(1, 2) * weights_r[i].inv() * dyn[i][1].T * grad_own)
        for i in range(big_n):
            xdot.extend(list(dyn[i][0] + dyn[i][1] * inputs[i]))
        if moving:
            xdot.extend(self._leader_dynamics(problem["leader_model"], leader))
        xdot_m = sympy.Matrix(xdot)
        costs, hamiltonians = [], []
        for i in range(big_n):
            cost = (inputs[i].T * weights_r[i] * inputs[i])[0, 0]
            for l, j, w in problem.get("r_cross", []):
                if int(l) == i:
                    uj = inputs[int(j)]
                    cost += (uj.T * sympy.Matrix(np.asarray(w, dtype=np.float64)) * uj)[0, 0]
            cost += self._state_cost(problem, i, leader)
            costs.append(cost)
            hamiltonians.append(cost + (grads[i] * xdot_m)[0, 0])
        self._compile(values, costs, hamiltonians, xdot)

    def _leader_dynamics(self, model: Mapping[str, Any], leader: Any) -> list[Any]:
        names = dict(model.get("params", {}))
        state = list(model["state"])
        if len(state) != self.n_states or len(model["f"]) != self.n_states:
            raise InvalidInput(f"leader_model: expected {self.n_states} states and f")
        names.update({s: leader[k] for k, s in enumerate(state)})
        return [to_sympy(e, names, key="leader_model.f") for e in model["f"]]

    def _state_cost(self, problem: Mapping[str, Any], i: int, leader: Any) -> Any:
        """Agent i's state cost: report (22), or the graphical game's delta_i^T Q_i delta_i."""
        n, big_n = self.n_states, self.n_agents
        links = np.asarray(problem["links"]) != 0
        pin = np.asarray(problem["pinning"], dtype=np.float64)
        xi = self.x[i * n : (i + 1) * n, 0]
        others = [self.x[j * n : (j + 1) * n, 0] for j in range(big_n) if j != i and links[i, j]]
        if problem.get("form", "report") == "graphical_game":
            delta = pin[i] * (xi - leader)
            for xj in others:
                delta += xi - xj
            q_i = sympy.Matrix(np.asarray(problem["q_agent"][i], dtype=np.float64))
            return (delta.T * q_i * delta)[0, 0]
        q = np.asarray(problem["q"], dtype=np.float64)
        cost = sympy.Integer(0)
        for j in range(big_n):
            if j != i and links[i, j]:
                d = xi - self.x[j * n : (j + 1) * n, 0]
                cost += (d.T * sympy.Matrix(q[i, j]) * d)[0, 0]
        if pin[i] > 0:
            d = xi - leader
            q0 = sympy.Matrix(np.asarray(problem["q_leader"], dtype=np.float64))
            cost += pin[i] * (d.T * q0 * d)[0, 0]
        return cost

    def _agent(self, agent: Mapping[str, Any], i: int, key: str) -> tuple[Any, Any]:
        n = self.n_states
        state, names = list(agent["state"]), dict(agent.get("params", {}))
        if len(state) != n:
            raise InvalidInput(f"{key}.state: expected {n} names, got {len(state)}")
        names.update({s: self.x[i * n + k] for k, s in enumerate(state)})
        f = sympy.Matrix([to_sympy(e, names, key=f"{key}.f") for e in agent["f"]])
        g = sympy.Matrix([[to_sympy(e, names, key=f"{key}.g") for e in row] for row in agent["g"]])
        if f.shape != (n, 1) or g.shape[0] != n or g.shape[1] != len(agent["input"]):
            raise InvalidInput(f"{key}: f must have {n} rows and g must be {n} x m")
        return f, g

    def _basis(self, basis: Mapping[str, Any], leader: Any, key: str) -> Any:
        names: dict[str, Any] = {}
        for name, agent, k in basis["variables"]:
            if int(agent) == -1 and 0 <= int(k) < self.n_states:
                names[str(name)] = leader[int(k)]
            elif 0 <= int(agent) < self.n_agents and 0 <= int(k) < self.n_states:
                names[str(name)] = self.x[int(agent) * self.n_states + int(k)]
            else:
                raise InvalidInput(f"{key}.variables: no agent {agent} state {k}")
        return sympy.Matrix(
            [to_sympy(e, names, key=f"{key}.functions") for e in basis["functions"]]
        )

    def values(self, x: FloatArray, theta: FloatArray) -> FloatArray:
        """``V_i(x)`` for every agent: (N,)."""
        return self._values(x[:, None], theta)[:, 0]

    def hjb(self, samples: FloatArray, theta: FloatArray) -> FloatArray:
        """The HJB residuals H_i at sample states (S, N n): (N, S)."""
        return self._hamiltonians(samples.T, theta)

    def actual_costs(
        self, x0: FloatArray, theta: FloatArray, horizon: float
    ) -> tuple[FloatArray, FloatArray]:
        """J_i of the joint policy from x0 over ``horizon``, and the running costs at the end."""
        dim = x0.size

        def rhs(_t: float, z: FloatArray) -> FloatArray:
            return self._flow(z[:dim, None], theta)[:, 0]

        sol = solve_ivp(
            rhs,
            (0.0, horizon),
            np.concatenate([x0, np.zeros(self.n_agents)]),
            method="DOP853",
            rtol=1e-12,
            atol=1e-13,
        )
        if not sol.success:
            nan = np.full(self.n_agents, np.nan)
            return nan, nan
        end = sol.y[:, -1]
        return end[dim:], self._costs(end[:dim, None], theta)[:, 0]


def _vector(args: list[Any], exprs: Sequence[Any]) -> Callable[[FloatArray, FloatArray], Any]:
    """``(X (d, S), theta) -> (len(exprs), S)``: one lambdified call, constants broadcast."""
    fn = sympy.lambdify(args, list(exprs), modules="numpy", cse=True)

    def evaluate(x: FloatArray, theta: FloatArray) -> FloatArray:
        out = fn(list(x), list(np.asarray(theta, dtype=np.float64)))
        return np.array(
            [np.broadcast_to(np.asarray(v, dtype=np.float64), x.shape[1:]) for v in out]
        )

    return evaluate
