"""The network optimal-control problem of report (22): agents, a fixed topology, costs, a leader.

A :class:`NetworkOCP` holds the agents ``x_i' = f_i(x_i) + g_i(x_i) u_i`` on a fixed topology S,
the costs of (22) and an optional static leader x_0 (agents with ``b_i0 > 0`` pay
``b_i0 (x_i - x_0)^T Q_0 (x_i - x_0)``; one agent regulated to the origin is N = 1 with a leader
at 0).  The residuals derived from it are in :mod:`optcoord.optimal.residuals`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.errors import DimensionError, SpecError
from optcoord.model.agents import AgentModel
from optcoord.model.leader import LeaderModel
from optcoord.model.problem import MultiagentProblem
from optcoord.model.records import Record
from optcoord.optimal.weights import Weights, read_cost_weights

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
    form : ``report`` or ``graphical_game`` (:data:`~optcoord.model.problem.COST_FORMS`)
    q_agent : tuple of (n, n) ndarray
        ``graphical_game``: Q_i of the neighbourhood error (``q`` is then empty).
    r_cross : dict (i, j) -> (m_j, m_j) ndarray
        R_ij: the weight of neighbour j's input in agent i's cost (absent: 0).
    leader_model : LeaderModel or None
        Leader dynamics x_0' = f_0(x_0): the leader's state is then the last block of the
        network state X = (x_1, ..., x_N, x_0) (:attr:`state_size` = (N + 1) n) and ``leader``
        is x_0(0); None: a static leader at ``leader``.
    """

    agents: tuple[AgentModel, ...]
    links: NDArray[np.bool_]
    q: dict[tuple[int, int], FloatArray]
    r: tuple[FloatArray, ...]
    pinning: FloatArray
    leader: FloatArray
    q_leader: FloatArray
    form: str = "report"
    q_agent: tuple[FloatArray, ...] = ()
    r_cross: dict[tuple[int, int], FloatArray] = field(default_factory=dict)
    leader_model: LeaderModel | None = None

    kind: ClassVar[str] = "network"
    shared_state: ClassVar[bool] = False

    @classmethod
    def build(
        cls,
        agents: Sequence[AgentModel],
        links: ArrayLike,
        *,
        q: Weights = 1.0,
        r: Weights = 1.0,
        pinning: ArrayLike | None = None,
        leader: ArrayLike | None = None,
        q_leader: ArrayLike | None = None,
        form: str = "report",
        r_cross: Weights | None = None,
        leader_model: LeaderModel | None = None,
    ) -> NetworkOCP:
        """From a 0/1 matrix S (diagonal ignored) and the weights.

        ``q``: ``report`` - a number or n x n matrix for every link, or a dict (i, j) -> weight
        for every link; ``graphical_game`` - one for every agent, or a list of one per agent.
        ``r``: a number or matrix for every agent, or a list of one per agent.  ``q_leader``
        (default the uniform ``q``, else I) weighs the leader term of the agents with
        ``pinning`` b_i0 > 0; ``r_cross`` (default none) is R_ij, one weight for every link or a
        dict per link.  ``leader_model`` gives the leader dynamics (``leader`` is then its
        initial state).

        Raises
        ------
        DimensionError
            For a shape that does not fit, or a weight that is not symmetric positive
            semidefinite (Q, R_ij) or positive definite (R_i), naming it.
        """
        n = agents[0].n_states
        if leader_model is not None:
            if leader_model.n_states != n:
                raise DimensionError(
                    f"leader_model: expected {n} states, got {leader_model.n_states}"
                )
            leader = leader_model.initial
        w = read_cost_weights(
            links,
            n,
            [a.n_inputs for a in agents],
            form=form,
            q=q,
            r=r,
            q_leader=q_leader,
            r_cross=r_cross,
            pinning=pinning,
        )
        return cls(
            agents=tuple(agents),
            links=w.links,
            q=w.q,
            r=w.r,
            pinning=w.pinning,
            leader=np.zeros(n) if leader is None else np.asarray(leader, dtype=np.float64),
            q_leader=w.q_leader,
            form=form,
            q_agent=w.q_agent,
            r_cross=w.r_cross,
            leader_model=leader_model,
        )

    @classmethod
    def from_problem(cls, problem: MultiagentProblem) -> NetworkOCP:
        """From a problem file: the first matrix of its network (policy iteration assumes a
        fixed topology, approximate-PI paper Sec. 2), its [cost] and a static leader.

        A ``leader_signal`` must be constant (no ``t``) or give the leader's dynamics (``f``);
        without one the leader is at 0.
        """
        if not problem.agents or problem.cost is None:
            raise SpecError(
                problem.source, "agents", "policy iteration needs [[agents]] and [cost]"
            )
        if len(problem.network) > 1:
            raise SpecError(
                problem.source,
                "network.matrices",
                f"policy iteration needs one fixed matrix (the approximate-PI paper's fixed S), "
                f"got {len(problem.network)}: give one matrix (for example the union of the "
                "period, or the matrix the agents spend most time in), or on this switching "
                "network use `optcoord synth gains` (sign consensus, Theorems 1-2) or "
                "`optcoord check completeness`",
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
        if problem.leader_model is not None:
            leader = problem.leader_model.initial
        cost = problem.cost
        q0 = cost.leader_weight if cost.leader_weight is not None else np.eye(n)
        return cls(
            agents=problem.agents,
            links=s,
            q={k: v for k, v in cost.link_weights.items() if s[k]},
            r=cost.input_weights,
            pinning=pin.astype(float),
            leader=leader,
            q_leader=q0,
            form=cost.form,
            q_agent=tuple(cost.agent_weights),
            r_cross={k: v for k, v in cost.cross_weights.items() if s[k]},
            leader_model=problem.leader_model,
        )

    def policy_functions(self, problem: MultiagentProblem) -> list[ca.Function] | None:
        """The problem file's initial policies as CasADi Functions of X; None if any is absent.

        In agent i's ``policy``, its own state names are its variables and ``name[j]`` is
        agent j's."""
        if not problem.policies or any(p is None for p in problem.policies):
            return None
        x = ca.SX.sym("X", self.state_size)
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

    @property
    def moving(self) -> bool:
        """Whether the leader has dynamics (its state is then part of X)."""
        return self.leader_model is not None

    @property
    def state_size(self) -> int:
        """Length of the network state X: N n, or (N + 1) n with leader dynamics."""
        return (self.n_agents + int(self.moving)) * self.n_states

    def leader_state(self, x: ca.SX) -> ca.SX | ca.DM:
        """x_0 in X: its last block with leader dynamics, else the constant ``leader``."""
        if self.moving:
            return x[self.n_agents * self.n_states :]
        return ca.DM(self.leader)

    def network_state(self, agents: ArrayLike) -> FloatArray:
        """X from the agents' states (N, n) or (N n,): with leader dynamics, x_0(0) appended."""
        x = np.asarray(agents, dtype=np.float64).ravel()
        if x.size != self.n_agents * self.n_states:
            raise DimensionError(
                f"agents' states: expected {self.n_agents * self.n_states} numbers"
            )
        return np.concatenate([x, self.leader]) if self.moving else x

    @property
    def consensus_subspace(self) -> bool:
        """Leaderless agents (more than one): consensus, a subspace of equilibria, is the goal."""
        return not self.pinning.any() and self.n_agents > 1

    def equilibrium(self) -> FloatArray:
        """X with every agent at the leader (or at the origin); with leader dynamics, every
        agent and the leader at x_0(0) (the linearisation point of the tracking error at the
        start of the leader's motion)."""
        rest = self.leader if (self.pinning.any() or self.moving) else np.zeros(self.n_states)
        return self.network_state(np.tile(rest, self.n_agents))

    def record_arrays(
        self, t: FloatArray, states: FloatArray, inputs: FloatArray
    ) -> dict[str, FloatArray]:
        """``t``, ``x`` (T, N, n), ``u`` (T, N, m) and, with a leader, ``x0`` (T, n) from
        sampled X (T, state_size) and inputs (T, N m)."""
        big_n, n, m = self.n_agents, self.n_states, self.input_sizes[0]
        out = {
            "t": t,
            "x": states[:, : big_n * n].reshape(t.size, big_n, n),
            "u": inputs.reshape(t.size, big_n, m),
        }
        if self.moving:
            out["x0"] = states[:, big_n * n :]
        elif self.pinning.any():
            out["x0"] = np.broadcast_to(self.leader, (t.size, n)).copy()
        return out

    def record_samples(self, record: Record, min_samples: int) -> tuple[FloatArray, FloatArray]:
        """The record checked against the network (agents, sizes, a leader iff it moves) as
        X (T, state_size) and the inputs (T, N, m); with leader dynamics the recorded x_0(t) is
        the last block of X."""
        record.check_against(
            n_agents=self.n_agents,
            n_states=self.n_states,
            n_inputs=self.input_sizes[0],
            leader=self.moving,
            min_samples=min_samples,
        )
        states = record.x.reshape(record.t.size, self.n_agents * self.n_states)
        if self.moving:
            if record.leader is None:
                raise DimensionError("record: the problem's leader moves: the record needs x0")
            states = np.hstack([states, record.leader])
        return np.asarray(states, dtype=np.float64), record.u

    def to_data(self) -> dict[str, Any]:
        """The problem of report (22) as plain data (lists, arrays, expression strings).

        Keys: ``agents`` (per agent ``state``, ``input``, ``f``, ``g`` as strings and
        ``params``), ``links`` (N, N) 0/1, ``q`` (N, N, n, n) with zeros where there is no link,
        ``r`` (N, m, m) as a list, ``pinning`` (N,), ``leader`` (n,), ``q_leader`` (n, n),
        ``form`` (``report`` or ``graphical_game``), ``q_agent`` (N, n, n; the graphical game's
        Q_i, else empty) and ``r_cross`` (a list of ``[i, j, R_ij]``) and, with leader dynamics,
        ``leader_model`` (``state`` names and ``f`` strings; ``leader`` is then x_0(0) and the
        leader's state the last block of X).
        """
        q = np.zeros((self.n_agents, self.n_agents, self.n_states, self.n_states))
        for (i, j), weight in self.q.items():
            q[i, j] = weight
        model = self.leader_model
        return {
            "agents": [
                {
                    "state": list(a.state),
                    "input": list(a.inputs),
                    "f": [e.text for e in a.f],
                    "g": [[e.text for e in row] for row in a.g],
                    "params": {k: float(v) for k, v in a.params.items()},
                }
                for a in self.agents
            ],
            "links": self.links.astype(int),
            "q": q,
            "r": [np.asarray(r, dtype=np.float64) for r in self.r],
            "pinning": np.asarray(self.pinning, dtype=np.float64),
            "leader": np.asarray(self.leader, dtype=np.float64),
            "q_leader": np.asarray(self.q_leader, dtype=np.float64),
            "form": self.form,
            "q_agent": [np.asarray(w, dtype=np.float64) for w in self.q_agent],
            "r_cross": [
                [i, j, np.asarray(w, dtype=np.float64)] for (i, j), w in self.r_cross.items()
            ],
            "leader_model": (
                None
                if model is None
                else {
                    "state": list(model.state),
                    "f": [e.text for e in model.f],
                    "params": {k: float(v) for k, v in model.params.items()},
                }
            ),
        }

    @property
    def input_sizes(self) -> tuple[int, ...]:
        """m_i of every agent."""
        return tuple(a.n_inputs for a in self.agents)

    def input_matrix(self, i: int, x: ca.SX) -> ca.SX:
        """G_i(X): agent i's input matrix in the network state (g_i(x_i) in its block)."""
        _, g = self.agents[i].casadi_functions()
        n = self.n_states
        above = ca.SX.zeros(i * n, self.agents[i].n_inputs)
        below = ca.SX.zeros(self.state_size - (i + 1) * n, self.agents[i].n_inputs)
        return ca.vertcat(above, g(self.agent_state(x, i)), below)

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
        if self.leader_model is not None:
            parts.append(self.leader_model.casadi_function()(self.leader_state(x)))
        return ca.vertcat(*parts)

    def _neighbourhood_error(self, i: int, xi: ca.SX, x: ca.SX) -> ca.SX:
        """``delta_i = sum_j s_ij (x_i - x_j) + b_i0 (x_i - x_0)`` (graphical game)."""
        delta = self.pinning[i] * (xi - self.leader_state(x))
        for j in self.neighbours(i):
            delta += xi - self.agent_state(x, j)
        return delta

    def running_cost_samples(
        self,
        i: int,
        states: FloatArray,
        u_i: FloatArray,
        inputs: Sequence[FloatArray] | None = None,
    ) -> FloatArray:
        """:meth:`running_cost` at T samples: stacked states (T, N n), inputs (T, m_i) -> (T,);
        ``inputs`` (every agent's (T, m_j)) is needed when the cost weighs neighbours' inputs."""
        x = np.asarray(states, dtype=np.float64).reshape(states.shape[0], -1, self.n_states)
        leader = x[:, self.n_agents] if self.moving else self.leader
        cost = np.einsum("tm,mk,tk->t", u_i, self.r[i], u_i)
        cost += self._cross_samples(i, inputs)
        if self.form == "graphical_game":
            d = self.pinning[i] * (x[:, i] - leader)
            for j in self.neighbours(i):
                d = d + x[:, i] - x[:, j]
            return np.asarray(cost + np.einsum("tn,nk,tk->t", d, self.q_agent[i], d))
        for j in self.neighbours(i):
            d = x[:, i] - x[:, j]
            cost += np.einsum("tn,nk,tk->t", d, self.q[(i, j)], d)
        if self.pinning[i] > 0:
            d = x[:, i] - leader
            cost += self.pinning[i] * np.einsum("tn,nk,tk->t", d, self.q_leader, d)
        return np.asarray(cost, dtype=np.float64)

    def _cross_samples(self, i: int, inputs: Sequence[FloatArray] | None) -> FloatArray | float:
        terms = [(j, w) for (l, j), w in self.r_cross.items() if l == i]
        if not terms:
            return 0.0
        if inputs is None:
            raise DimensionError(f"agent {i}'s cost weighs its neighbours' inputs: give `inputs`")
        return sum(np.einsum("tm,mk,tk->t", inputs[j], w, inputs[j]) for j, w in terms)

    def running_cost(
        self, i: int, x: ca.SX, u_i: ca.SX, inputs: Sequence[ca.SX] | None = None
    ) -> ca.SX:
        """Agent i's running cost: ``report`` (22) ``sum_j (x_i - x_j)^T Q_ij (x_i - x_j) +
        b_i0 (x_i - x_0)^T Q_0 (x_i - x_0) + u_i^T R_i u_i``, or ``graphical_game``
        ``delta_i^T Q_i delta_i + u_i^T R_i u_i``; both plus ``sum_j u_j^T R_ij u_j`` over the
        neighbours' inputs (``inputs``, every agent's, needed when some R_ij is given)."""
        xi = self.agent_state(x, i)
        cost = ca.mtimes([u_i.T, ca.DM(self.r[i]), u_i])
        for (l, j), w in self.r_cross.items():
            if l == i:
                if inputs is None:
                    raise DimensionError(
                        f"agent {i}'s cost weighs its neighbours' inputs: give `inputs`"
                    )
                cost += ca.mtimes([inputs[j].T, ca.DM(w), inputs[j]])
        if self.form == "graphical_game":
            d = self._neighbourhood_error(i, xi, x)
            return cost + ca.mtimes([d.T, ca.DM(self.q_agent[i]), d])
        for j in self.neighbours(i):
            d = xi - self.agent_state(x, j)
            cost += ca.mtimes([d.T, ca.DM(self.q[(i, j)]), d])
        if self.pinning[i] > 0:
            d = xi - self.leader_state(x)
            cost += self.pinning[i] * ca.mtimes([d.T, ca.DM(self.q_leader), d])
        return cost
