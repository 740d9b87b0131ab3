"""Batch Q-policy iteration from logged transitions, without the model.

For discrete-time agents ``x_i(k+1) = F_i(x_i(k), u_i(k))`` a record's consecutive samples of an
episode are transitions ``(X_k, U_k, X_{k+1})``.  Agent i's Q-function is quadratic in
``z_i = (x_i - x_j for j in N_i, x_i - x_0 if pinned, u_i, u_j for j in N_i)``: its neighbours'
inputs are arguments, because the logged transitions carry the inputs the neighbours actually
applied (the behaviour), not those of the target policy.  Each iteration:

1. **evaluation** (LSTD-Q, report 5.2.2's projection as batch least squares), for every agent:
   ``phi_i(z_k)^T theta_i = r_i(X_k, u_i(k)) + gamma phi_i(z'_{k+1})^T theta_i`` with ``z'`` the
   next state and the target joint policy's inputs there;
2. **improvement**: the joint greedy policy - every agent at the minimiser of its Q-function
   given the others' inputs - solves one linear system for quadratic Q (the stationarity
   ``dQ_i/du_i = 0`` of all agents together): ``u = -K X``.

It stops when ``max_i ||theta_i^{l+1} - theta_i^l||^2 <= epsilon``.  A regression whose rank is
below its unknowns is ``excitation_lost``; a joint greedy system that is singular is
``no_greedy_policy``.  Statuses: :data:`Q_RECORD_STATUSES`.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from optcoord.errors import DimensionError
from optcoord.model.records import Record
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.results import Result

__all__ = ["Q_RECORD_STATUSES", "QRecordResult", "q_iteration_from_record"]

FloatArray = NDArray[np.float64]

Q_RECORD_STATUSES = ("converged", "max_iterations", "excitation_lost", "no_greedy_policy")
"""Statuses of :class:`QRecordResult`; only ``converged`` is a success."""


@dataclass(frozen=True)
class QRecordResult(Result):
    """Learned Q-functions and the joint greedy policy ``u = -gain X``.

    ``theta[i][p]`` weighs ``z_a z_b`` for ``(a, b) = pairs[i][p]``, ``z`` named by
    ``variables[i]`` (differences, then inputs).
    """

    STATUSES: ClassVar[tuple[str, ...]] = Q_RECORD_STATUSES
    SUCCESSES: ClassVar[frozenset[str] | None] = frozenset({"converged"})

    theta: tuple[FloatArray, ...]
    gain: FloatArray
    variables: tuple[tuple[str, ...], ...]
    pairs: tuple[tuple[tuple[int, int], ...], ...]
    iterations: int
    history: tuple[float, ...]


class _Agent:
    """Agent i's quadratic Q basis: z_i = L_i (X, U) (a linear map), phi = monomials of z."""

    def __init__(self, i: int, ocp: NetworkOCP) -> None:
        n_agents, n = ocp.n_agents, ocp.n_states
        ms = [a.n_inputs for a in ocp.agents]
        offsets = np.concatenate([[0], np.cumsum(ms)]).astype(int)
        width_x, width_u = n_agents * n, int(offsets[-1])
        rows, names = [], []
        for j in ocp.neighbours(i):
            for k in range(n):
                row = np.zeros(width_x + width_u + 1)
                row[i * n + k], row[j * n + k] = 1.0, -1.0
                rows.append(row)
                names.append(f"x{i}_{k}-x{j}_{k}")
        if ocp.pinning[i] > 0:
            for k in range(n):
                row = np.zeros(width_x + width_u + 1)
                row[i * n + k], row[-1] = 1.0, -float(ocp.leader[k])  # x_i - x_0 (a constant)
                rows.append(row)
                names.append(f"x{i}_{k}-l_{k}")
        self.inputs: dict[int, list[int]] = {}
        for j in [i, *ocp.neighbours(i)]:
            self.inputs[j] = []
            for c in range(ms[j]):
                row = np.zeros(width_x + width_u + 1)
                row[width_x + offsets[j] + c] = 1.0
                self.inputs[j].append(len(rows))
                rows.append(row)
                names.append(f"u{j}_{c}")
        self.map = np.asarray(rows)  # z = map @ (X, U, 1)
        self.names = tuple(names)
        self.pairs = list(itertools.combinations_with_replacement(range(len(rows)), 2))
        self.offsets = offsets

    def z(self, states: FloatArray, inputs: FloatArray) -> FloatArray:
        ones = np.ones((states.shape[0], 1))
        return np.asarray(np.hstack([states, inputs, ones]) @ self.map.T, dtype=np.float64)

    def phi(self, z: FloatArray) -> FloatArray:
        return np.stack([z[:, a] * z[:, b] for a, b in self.pairs], axis=1)

    def hessian(self, theta: FloatArray) -> FloatArray:
        """H with z^T H z = phi(z)^T theta."""
        size = self.map.shape[0]
        h = np.zeros((size, size))
        for (a, b), w in zip(self.pairs, theta, strict=True):
            if a == b:
                h[a, a] += w
            else:
                h[a, b] += w / 2
                h[b, a] += w / 2
        return h


def q_iteration_from_record(
    record: Record,
    ocp: NetworkOCP,
    initial_gain: FloatArray,
    *,
    gamma: float = 0.98,
    epsilon: float = 1e-14,
    max_iterations: int = 50,
    rank_tolerance: float = 1e-10,
) -> QRecordResult:
    """Learn every agent's Q-function and the joint greedy policy from logged transitions.

    Parameters
    ----------
    record : Record
        Consecutive samples of an episode are one step ``k -> k + 1`` of the discrete-time
        agents (``t`` is only their order), made under any exploring inputs.
    ocp : NetworkOCP
        Topology, costs (22) per step, static leader; its f and g are never read.
    initial_gain : (sum m_i, N n) array
        The initial target joint policy ``u = -K X`` (stabilising).
    gamma : float
        Discount in (0, 1].
    """
    # Long on purpose: the loop reads as the algorithm - evaluate all agents, then one joint
    # greedy step.
    if not 0 < gamma <= 1:
        raise DimensionError(f"gamma: expected a number in (0, 1], got {gamma}")
    if ocp.pinning.any() and np.any(ocp.leader != 0):
        raise DimensionError(
            "leader: away from the origin the greedy policy is affine; record the states "
            "relative to the leader (x - x_0)"
        )
    n_agents, n = ocp.n_agents, ocp.n_states
    ms = [a.n_inputs for a in ocp.agents]
    record.check_against(n_agents=n_agents, n_states=n, n_inputs=ms[0], leader=False, min_samples=2)
    states = record.x.reshape(record.t.size, -1)
    inputs = record.u.reshape(record.t.size, -1)
    now = np.concatenate([np.arange(p.start, p.stop - 1) for p in record.episodes()])
    agents = [_Agent(i, ocp) for i in range(n_agents)]
    gain = np.asarray(initial_gain, dtype=np.float64)
    if gain.shape != (sum(ms), n_agents * n):
        raise DimensionError(
            f"initial_gain: expected ({sum(ms)}, {n_agents * n}), got {gain.shape}"
        )
    offsets = agents[0].offsets
    blocks = [inputs[now, offsets[j] : offsets[j + 1]] for j in range(n_agents)]
    costs = [ocp.running_cost_samples(i, states[now], blocks[i], blocks) for i in range(n_agents)]
    theta = [np.zeros(len(a.pairs)) for a in agents]
    history: list[float] = []
    for iteration in range(1, max_iterations + 1):
        target_next = states[now + 1] @ -gain.T
        new = []
        for i, agent in enumerate(agents):
            a = agent.phi(agent.z(states[now], inputs[now])) - gamma * agent.phi(
                agent.z(states[now + 1], target_next)
            )
            sv = np.linalg.svd(a, compute_uv=False)
            rank = int(np.sum(sv > rank_tolerance * sv[0])) if sv.size and sv[0] > 0 else 0
            if rank < a.shape[1]:
                return _result(
                    "excitation_lost",
                    f"excitation lost at iteration {iteration}, agent {i}: rank {rank} of "
                    f"{a.shape[1]} unknowns",
                    theta,
                    gain,
                    agents,
                    iteration,
                    history,
                )
            new.append(np.asarray(np.linalg.lstsq(a, costs[i], rcond=None)[0], dtype=np.float64))
        change = max(float(np.sum((x - y) ** 2)) for x, y in zip(new, theta, strict=True))
        theta = new
        history.append(change)
        greedy = _joint_greedy(agents, theta, n_agents * n, ms)
        if greedy is None:
            return _result(
                "no_greedy_policy",
                f"iteration {iteration}: the agents' stationarity conditions are singular",
                theta,
                gain,
                agents,
                iteration,
                history,
            )
        gain = greedy
        if iteration > 1 and change <= epsilon:
            return _result(
                "converged",
                f"converged in {iteration} iterations (change {change:.3g})",
                theta,
                gain,
                agents,
                iteration,
                history,
            )
    return _result(
        "max_iterations",
        f"no convergence in {max_iterations} iterations",
        theta,
        gain,
        agents,
        max_iterations,
        history,
    )


def _joint_greedy(
    agents: Sequence[_Agent], theta: Sequence[FloatArray], width_x: int, ms: Sequence[int]
) -> FloatArray | None:
    """``K`` of ``u = -K X`` with every dQ_i/du_i = 0 (a constant leader offset must vanish at
    the equilibrium; it is dropped with the constant column)."""
    total = int(sum(ms))
    lhs = np.zeros((total, total))
    rhs = np.zeros((total, width_x))
    offsets = agents[0].offsets
    for i, agent in enumerate(agents):
        h = agent.hessian(theta[i])
        mine = agent.inputs[i]
        # dQ/du_i = 2 H[mine, :] z, z = map (X, U, 1): linear in X and U (no constant: the
        # leader is at the origin)
        grad = h[mine] @ agent.map  # (m_i, width_x + total + 1)
        lhs[offsets[i] : offsets[i + 1]] = grad[:, width_x : width_x + total]
        rhs[offsets[i] : offsets[i + 1]] = grad[:, :width_x]
    if np.linalg.matrix_rank(lhs) < total:
        return None
    return np.asarray(np.linalg.solve(lhs, rhs), dtype=np.float64)  # lhs U = -rhs X


def _result(
    status: str,
    message: str,
    theta: Sequence[FloatArray],
    gain: FloatArray,
    agents: Sequence[_Agent],
    iterations: int,
    history: Sequence[float],
) -> QRecordResult:
    variables = tuple(a.names for a in agents)
    pairs = tuple(tuple(agent.pairs) for agent in agents)
    return QRecordResult(
        status,
        status == "converged",
        message,
        tuple(theta),
        gain,
        variables,
        pairs,
        iterations,
        tuple(history),
    )
