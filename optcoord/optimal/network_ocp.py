"""The network optimal-control problem of report (22): agents, a fixed topology, costs, a leader.

A :class:`NetworkOCP` holds the agents ``x_i' = f_i(x_i) + g_i(x_i) u_i`` on a fixed topology S,
the costs of (22) and an optional static leader x_0 (agents with ``b_i0 > 0`` pay
``b_i0 (x_i - x_0)^T Q_0 (x_i - x_0)``; one agent regulated to the origin is N = 1 with a leader
at 0).  The residuals derived from it are in :mod:`optcoord.optimal.residuals`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.errors import DimensionError, SpecError
from optcoord.model.agents import AgentModel
from optcoord.model.problem import MultiagentProblem

__all__ = ["NetworkOCP"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class NetworkOCP:
    """Agents, a fixed topology and the costs of report (22).

    Attributes
    ----------
    agents : tuple of AgentModel
    links : (N, N) bool ndarray
        ``links[i, j]``: agent i receives from j (diagonal False).
    q : dict (i, j) -> (n, n) ndarray
    r : tuple of (m_i, m_i) ndarray
    pinning : (N,) ndarray
        ``b_i0``.
    leader : (n,) ndarray
        The static leader state x_0.
    q_leader : (n, n) ndarray
        Weight of the leader term.
    """

    agents: tuple[AgentModel, ...]
    links: NDArray[np.bool_]
    q: dict[tuple[int, int], FloatArray]
    r: tuple[FloatArray, ...]
    pinning: FloatArray
    leader: FloatArray
    q_leader: FloatArray

    @classmethod
    def build(
        cls,
        agents: Sequence[AgentModel],
        links: ArrayLike,
        *,
        q: ArrayLike = 1.0,
        r: ArrayLike = 1.0,
        pinning: ArrayLike | None = None,
        leader: ArrayLike | None = None,
        q_leader: ArrayLike | None = None,
    ) -> NetworkOCP:
        """From a 0/1 matrix S (diagonal ignored) and uniform weights: ``q`` (a number or n x n)
        for every link, ``r`` (a number or m x m) for every agent, ``q_leader`` (default ``q``)
        for the leader term of the agents with ``pinning`` b_i0 > 0."""
        s = np.asarray(links) != 0
        n_agents = len(agents)
        if s.shape != (n_agents, n_agents):
            raise DimensionError(f"links: expected {n_agents} x {n_agents}, got {s.shape}")
        np.fill_diagonal(s, False)
        n = agents[0].n_states
        qm = np.asarray(q, dtype=np.float64)
        q_link = qm * np.eye(n) if qm.ndim == 0 else qm
        rm = np.asarray(r, dtype=np.float64)
        r_agent = tuple(rm * np.eye(a.n_inputs) if rm.ndim == 0 else rm for a in agents)
        q0 = q_link if q_leader is None else np.asarray(q_leader, dtype=np.float64)
        return cls(
            agents=tuple(agents),
            links=s,
            q={(int(i), int(j)): q_link for i, j in np.argwhere(s)},
            r=r_agent,
            pinning=(
                np.zeros(n_agents) if pinning is None else np.asarray(pinning, dtype=np.float64)
            ),
            leader=np.zeros(n) if leader is None else np.asarray(leader, dtype=np.float64),
            q_leader=q0 * np.eye(n) if q0.ndim == 0 else q0,
        )

    @classmethod
    def from_problem(cls, problem: MultiagentProblem) -> NetworkOCP:
        """From a problem file: the first matrix of its network (policy iteration assumes a
        fixed topology, approximate-PI paper Sec. 2), its [cost] and a static leader.

        A ``leader_signal`` must be constant (no ``t``); without one the leader is at 0.
        """
        if not problem.agents or problem.cost is None:
            raise SpecError(
                problem.source, "agents", "policy iteration needs [[agents]] and [cost]"
            )
        if len(problem.network) > 1:
            raise SpecError(
                problem.source,
                "network.matrices",
                "policy iteration needs one fixed matrix (the approximate-PI paper's fixed S)",
            )
        s = problem.network.matrices[0].to_dense().astype(bool)
        np.fill_diagonal(s, False)
        n = problem.agents[0].n_states
        pin = np.zeros(problem.n_agents) if problem.pinning is None else np.asarray(problem.pinning)
        leader = np.zeros(n)
        if problem.leader_signal is not None:
            if any("t" in e.names for e in problem.leader_signal):
                raise SpecError(
                    problem.source,
                    "leader_signal.x0",
                    "policy iteration needs a static leader (expressions without t)",
                )
            leader = np.array([float(e.to_casadi({})) for e in problem.leader_signal])
        q = {k: v for k, v in problem.cost.link_weights.items() if s[k]}
        q0 = problem.cost.leader_weight if problem.cost.leader_weight is not None else np.eye(n)
        return cls(
            agents=problem.agents,
            links=s,
            q=q,
            r=problem.cost.input_weights,
            pinning=pin.astype(float),
            leader=leader,
            q_leader=q0,
        )

    def policy_functions(self, problem: MultiagentProblem) -> list[ca.Function] | None:
        """The problem file's initial policies as CasADi Functions of X; None if any is absent.

        In agent i's ``policy``, its own state names are its variables and ``name[j]`` is
        agent j's."""
        if not problem.policies or any(p is None for p in problem.policies):
            return None
        x = ca.SX.sym("X", self.n_agents * self.n_states)
        out = []
        for i, (agent, exprs) in enumerate(zip(self.agents, problem.policies, strict=True)):
            table: dict[str, object] = {k: ca.DM(v) for k, v in agent.params.items()}
            for k, name in enumerate(agent.state):
                table[name] = x[i * self.n_states + k]
                for j in range(self.n_agents):
                    table[f"{name}[{j}]"] = x[j * self.n_states + k]
            out.append(
                ca.Function(f"u{i}", [x], [ca.vertcat(*[e.to_casadi(table) for e in exprs or ()])])
            )
        return out

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    @property
    def n_states(self) -> int:
        return self.agents[0].n_states

    def neighbours(self, i: int) -> list[int]:
        return [int(j) for j in np.flatnonzero(self.links[i])]

    def agent_state(self, x: ca.SX, i: int) -> ca.SX:
        n = self.n_states
        return x[i * n : (i + 1) * n]

    def dynamics(self, x: ca.SX, u: Sequence[ca.SX]) -> ca.SX:
        """X' for the stacked state and the inputs of every agent."""
        parts = []
        for i, agent in enumerate(self.agents):
            f, g = agent.casadi_functions()
            xi = self.agent_state(x, i)
            parts.append(f(xi) + g(xi) @ u[i])
        return ca.vertcat(*parts)

    def running_cost_samples(self, i: int, states: FloatArray, u_i: FloatArray) -> FloatArray:
        """:meth:`running_cost` at T samples: stacked states (T, N n), inputs (T, m_i) -> (T,)."""
        x = np.asarray(states, dtype=np.float64).reshape(states.shape[0], -1, self.n_states)
        cost = np.einsum("tm,mk,tk->t", u_i, self.r[i], u_i)
        for j in self.neighbours(i):
            d = x[:, i] - x[:, j]
            cost += np.einsum("tn,nk,tk->t", d, self.q[(i, j)], d)
        if self.pinning[i] > 0:
            d = x[:, i] - self.leader
            cost += self.pinning[i] * np.einsum("tn,nk,tk->t", d, self.q_leader, d)
        return np.asarray(cost, dtype=np.float64)

    def running_cost(self, i: int, x: ca.SX, u_i: ca.SX) -> ca.SX:
        """``sum_j (x_i - x_j)^T Q_ij (x_i - x_j) + b_i0 (x_i - x_0)^T Q_0 (x_i - x_0)
        + u_i^T R_i u_i`` (report (22))."""
        xi = self.agent_state(x, i)
        cost = ca.mtimes([u_i.T, ca.DM(self.r[i]), u_i])
        for j in self.neighbours(i):
            d = xi - self.agent_state(x, j)
            cost += ca.mtimes([d.T, ca.DM(self.q[(i, j)]), d])
        if self.pinning[i] > 0:
            d = xi - ca.DM(self.leader)
            cost += self.pinning[i] * ca.mtimes([d.T, ca.DM(self.q_leader), d])
        return cost
