"""Linear-quadratic oracles for the multiagent costs (report Sec. 5.1) and their pinned forms.

Agents ``x_i' = A_i x_i + B_i u_i`` (x_i in R^n) on links S, joint linear policies
``u_i = -K_i X`` on the stacked state X in R^{Nn}.  :class:`LQNetwork` holds the network and
one of two cost forms, and :meth:`LQNetwork.game` writes it as an
:class:`~optcoord.optimal.games.lq_games.LQGame` (Riccati best responses, coupled-Riccati Nash,
Lyapunov costs of joint policies are solved there):

* ``report`` - cost (22) with its leader term::

      J_i = int  sum_{j in N_i} (x_i - x_j)^T Q_ij (x_i - x_j) + b_i0 (x_i - x_0)^T Q_0 (x_i - x_0)
               + u_i^T R_i u_i + sum_{j in N_i} u_j^T R_ij u_j  dt;

* ``graphical_game`` - the neighbourhood-error cost of Vamvoudakis, Lewis & Hudas (Automatica
  2012), ``delta_i = sum_j s_ij (x_i - x_j) + b_i0 (x_i - x_0)``::

      J_i = int  delta_i^T Q_i delta_i + u_i^T R_i u_i + sum_{j in N_i} u_j^T R_ij u_j  dt.

**Leader.**  With a leader (some b_i0 > 0) the game is written in tracking-error coordinates
z = X - 1 kron x_0(t), with x_0' = A_0 x_0 (A_0 = 0: a static leader).  That is exact when
(A_i - A_0) x_0(t) = 0 along the leader's orbit, i.e. (A_i - A_0) annihilates the Krylov space
of (A_0, x_0(0)); otherwise the tracking error is driven by the leader, the infinite-horizon
cost is infinite, and :meth:`LQNetwork.build` refuses the network.

**The consensus subspace.**  Without a leader, C = {1 kron v} costs nothing and consensus
policies ignore it (K_i C = 0); for identical agents it is invariant, so closed loops are never
Hurwitz and the usual Lyapunov/Riccati equations in X are singular.  The game is then reduced
to *disagreement coordinates* ``delta = T^T X`` with T an orthonormal basis of the complement
of C (``T = W^T kron I_n``, W the (N-1) x N orthonormal rows orthogonal to 1); a Hurwitz
``T^T A_cl T`` is exactly "reaches consensus".  Nothing is regularised away.  When C is not
invariant (heterogeneous A_i) the full coordinates are used and a Hurwitz closed loop required.

Riccati and Lyapunov equations are solved by python-control (:func:`control.care`,
:func:`control.lyap`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import control
import numpy as np
import scipy.linalg as sla
import sympy
from numpy.typing import ArrayLike, NDArray

from optcoord.errors import DimensionError
from optcoord.optimal.games.lq_games import (
    CONVERGED,
    LQ_STATUSES,
    MAX_ITERATIONS,
    UNSTABLE,
    JointCost,
    LQGame,
    NashResult,
    RiccatiResult,
    best_response,
    joint_policy_cost,
    nash_equilibrium,
)
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.weights import Weights, read_cost_weights, square_weight

__all__ = [
    "LQ_STATUSES",
    "JointCost",
    "LQNetwork",
    "NashResult",
    "RiccatiResult",
    "best_response",
    "consensus_start",
    "joint_policy_cost",
    "kleinman",
    "linear_network",
    "nash_equilibrium",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LQNetwork:
    """Linear agents on links, a cost form and an optional linear leader.

    Attributes
    ----------
    a, b : tuple of (n, n) and (n, m_i) ndarray
    q : dict (i, j) -> (n, n) ndarray
        ``report``: Q_ij for every link j -> i.
    r : tuple of (m_i, m_i) ndarray
        R_i.
    links : (N, N) bool ndarray
        ``links[i, j]``: agent i receives from j (diagonal False).
    pinning : (N,) ndarray
        b_i0.
    q_leader : (n, n) ndarray
        ``report``: Q_0 of the leader term.
    form : ``report`` or ``graphical_game``
    q_agent : tuple of (n, n) ndarray
        ``graphical_game``: Q_i of the neighbourhood error.
    r_cross : dict (i, j) -> (m_j, m_j) ndarray
        R_ij, the weight of neighbour j's input in agent i's cost (absent: 0).
    leader : (n,) ndarray
        x_0(0) (a static leader's state).
    leader_matrix : (n, n) ndarray
        A_0 of x_0' = A_0 x_0.
    """

    a: tuple[FloatArray, ...]
    b: tuple[FloatArray, ...]
    q: dict[tuple[int, int], FloatArray]
    r: tuple[FloatArray, ...]
    links: NDArray[np.bool_]
    pinning: FloatArray
    q_leader: FloatArray
    form: str = "report"
    q_agent: tuple[FloatArray, ...] = ()
    r_cross: dict[tuple[int, int], FloatArray] = field(default_factory=dict)
    leader: FloatArray = field(default_factory=lambda: np.zeros(0))
    leader_matrix: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))

    @classmethod
    def build(  # Long on purpose: one validation per argument, in order.
        cls,
        a: Sequence[ArrayLike],
        b: Sequence[ArrayLike],
        links: ArrayLike,
        q: Weights = 1.0,
        r: Weights = 1.0,
        *,
        form: str = "report",
        pinning: ArrayLike | None = None,
        q_leader: ArrayLike | None = None,
        r_cross: Weights | None = None,
        leader: ArrayLike | None = None,
        leader_matrix: ArrayLike | None = None,
    ) -> LQNetwork:
        """From per-agent (A_i, B_i), a 0/1 matrix S of links and weights.

        ``q``: for ``report`` one number or n x n matrix for every link, or a dict per link;
        for ``graphical_game`` one for every agent or a sequence per agent (Q_i).  ``r``: one
        number or matrix for every agent, or a sequence per agent.  ``r_cross``: R_ij as one
        weight for every link or a dict per link (default none).  ``pinning``: b_i0 (default
        none); ``q_leader``: Q_0 (default: the uniform ``q``, else I); ``leader``: x_0(0)
        (default 0); ``leader_matrix``: A_0 (default 0, a static leader).

        Raises
        ------
        DimensionError
            For shapes that do not fit, weights that are not symmetric positive (semi)definite
            (checked by :class:`~optcoord.optimal.games.lq_games.LQGame`), or a leader whose motion
            drives the tracking error (see the module docstring).
        """
        am = tuple(np.atleast_2d(np.asarray(x, dtype=np.float64)) for x in a)
        bm = tuple(np.atleast_2d(np.asarray(x, dtype=np.float64)) for x in b)
        n = am[0].shape[0]
        if (
            len(am) != len(bm)
            or any(x.shape != (n, n) for x in am)
            or any(x.shape[0] != n for x in bm)
        ):
            raise DimensionError("a/b: expected N matrices A_i (n x n) and B_i (n x m_i)")
        w = read_cost_weights(
            links,
            n,
            [x.shape[1] for x in bm],
            form=form,
            q=q,
            r=r,
            q_leader=q_leader,
            r_cross=r_cross,
            pinning=pinning,
        )
        net = cls(
            a=am,
            b=bm,
            q=w.q,
            r=w.r,
            links=w.links,
            pinning=w.pinning,
            q_leader=w.q_leader,
            form=form,
            q_agent=w.q_agent,
            r_cross=w.r_cross,
            leader=np.zeros(n) if leader is None else np.asarray(leader, dtype=np.float64).ravel(),
            leader_matrix=(
                np.zeros((n, n)) if leader_matrix is None else square_weight(leader_matrix, n)
            ),
        )
        net.check_leader()
        return net

    @property
    def n_agents(self) -> int:
        return len(self.a)

    @property
    def n_states(self) -> int:
        return int(self.a[0].shape[0])

    @property
    def pinned(self) -> bool:
        """Whether some agent sees the leader (the game is then in tracking-error coordinates)."""
        return bool(self.pinning.any())

    def check_leader(self) -> None:
        """Refuse a leader whose orbit drives the tracking error ((A_i - A_0) x_0(t) != 0)."""
        if not self.pinned:
            return
        a0, n = self.leader_matrix, self.n_states
        krylov = np.column_stack([np.linalg.matrix_power(a0, k) @ self.leader for k in range(n)])
        scale = 1.0 + float(np.abs(krylov).max())
        for i, a in enumerate(self.a):
            drive = float(np.abs((a - a0) @ krylov).max())
            if drive > 1e-9 * scale * (1.0 + float(np.abs(a).max())):
                raise DimensionError(
                    f"agent {i}: (A_i - A_0) x_0(t) != 0 along the leader's motion (up to "
                    f"{drive:.3g}); the tracking error is driven and its cost infinite"
                )

    def coordinates(self, x: ArrayLike) -> FloatArray:
        """The game's coordinates of a network state X: X - 1 kron x_0 with a leader, else X.

        X is the agents' N n states, or (N + 1) n with the leader's current state at its end
        (a moving leader); otherwise x_0 is ``leader``."""
        xs = np.asarray(x, dtype=np.float64).ravel()
        size = self.n_agents * self.n_states
        leader = xs[size:] if xs.size > size else self.leader
        return xs[:size] - np.tile(leader, self.n_agents) if self.pinned else xs[:size]

    @property
    def width(self) -> int:
        """The columns of a feedback gain on z: the agents' N n states (a moving leader's
        columns excluded)."""
        return self.n_agents * self.n_states

    def rest_point(self, size: int) -> FloatArray:
        """Where a policy is linearised to read its gain: every agent (and a moving leader) at
        x_0(0) when pinned, else the origin; ``size`` is the length of X."""
        return np.tile(self.leader, size // self.n_states) if self.pinned else np.zeros(size)

    def start_gains(self) -> list[FloatArray]:
        """The consensus gains the Nash iteration starts from (:func:`consensus_start`)."""
        return consensus_start(self)

    def stacked(self) -> tuple[FloatArray, list[FloatArray]]:
        """``A = blockdiag(A_i)`` (Nn x Nn) and the input matrices ``B_i`` in full coordinates."""
        n, big_n = self.n_states, self.n_agents
        a_full = sla.block_diag(*self.a)
        b_full = []
        for i, b in enumerate(self.b):
            bi = np.zeros((n * big_n, b.shape[1]))
            bi[i * n : (i + 1) * n] = b
            b_full.append(bi)
        return a_full, b_full

    def state_weight(self, i: int) -> FloatArray:
        """``M_i``: ``z^T M_i z`` is agent i's state cost (of its form) in game coordinates."""
        n, big_n = self.n_states, self.n_agents
        if self.form == "graphical_game":
            row = np.zeros(big_n)
            row[i] = self.links[i].sum() + self.pinning[i]
            row[self.links[i]] = -1.0
            c = np.kron(row[None, :], np.eye(n))
            return np.asarray(c.T @ self.q_agent[i] @ c)
        m = np.zeros((n * big_n, n * big_n))
        for (l, j), q in self.q.items():
            if l == i:
                d = np.zeros(big_n)
                d[i], d[j] = 1.0, -1.0
                m += np.kron(np.outer(d, d), q)
        if self.pinning[i] > 0:
            e = np.zeros((big_n, big_n))
            e[i, i] = self.pinning[i]
            m += np.kron(e, self.q_leader)
        return m

    def disagreement_basis(self) -> FloatArray | None:
        """T (Nn x (N-1)n) orthonormal, orthogonal to the consensus subspace; None with a
        leader, or when that subspace is not invariant under the open loop (heterogeneous A_i)."""
        if self.pinned or any(not np.allclose(x, self.a[0], rtol=0, atol=1e-14) for x in self.a):
            return None
        big_n, n = self.n_agents, self.n_states
        w = sla.null_space(np.ones((1, big_n))).T  # (N-1) x N, orthonormal rows
        return np.asarray(np.kron(w.T, np.eye(n)), dtype=np.float64)

    def game(self) -> LQGame:
        """The network as an LQ game on z (X, or X - 1 kron x_0 with a leader)."""
        a_full, b_full = self.stacked()
        zero = [np.zeros((bj.shape[1], bj.shape[1])) for bj in self.b]
        r = [
            [
                self.r[i] if j == i else self.r_cross.get((i, j), zero[j])
                for j in range(self.n_agents)
            ]
            for i in range(self.n_agents)
        ]
        return LQGame.build(
            a_full,
            b_full,
            [self.state_weight(i) for i in range(self.n_agents)],
            r,
            reduction=self.disagreement_basis(),
        )


def consensus_start(net: LQNetwork) -> list[FloatArray]:
    """Gains from which the Nash iteration starts: every agent follows each neighbour and, when
    pinned, the leader (u_i = -B_i^T (sum_j (x_i - x_j) + b_i0 (x_i - x_0)))."""
    n = net.n_states
    start = [np.zeros((b.shape[1], n * net.n_agents)) for b in net.b]
    for i, b in enumerate(net.b):
        own = slice(i * n, (i + 1) * n)
        for j in np.flatnonzero(net.links[i]):
            start[i][:, own] += b.T
            start[i][:, j * n : (j + 1) * n] -= b.T
        start[i][:, own] += net.pinning[i] * b.T
    return start


def kleinman(
    a: ArrayLike,
    b: ArrayLike,
    q: ArrayLike,
    r: ArrayLike,
    k0: ArrayLike,
    *,
    tol: float = 1e-12,
    max_iterations: int = 50,
) -> RiccatiResult:
    """Kleinman's iteration for one agent: policy iteration on ``x' = A x + B u``.

    ``A_l = A - B K_l``; solve ``A_l^T P_l + P_l A_l + Q + K_l^T R K_l = 0`` (``lyap``), then
    ``K_{l+1} = R^{-1} B^T P_l``.  From a stabilising K_0 it converges quadratically to the
    stabilising solution of the ARE.  A non-stabilising K_0 is ``unstable``.
    """
    am, bm = np.atleast_2d(np.asarray(a, float)), np.atleast_2d(np.asarray(b, float))
    qm, rm = np.atleast_2d(np.asarray(q, float)), np.atleast_2d(np.asarray(r, float))
    k = np.atleast_2d(np.asarray(k0, float))
    p = np.full_like(am, np.nan)
    for it in range(1, max_iterations + 1):
        a_cl = am - bm @ k
        abscissa = float(np.linalg.eigvals(a_cl).real.max())
        if abscissa >= 0:
            return RiccatiResult(
                UNSTABLE,
                False,
                f"iteration {it - 1}: A - B K is not Hurwitz (spectral abscissa {abscissa:.3g})",
                k,
                p,
                it - 1,
            )
        weight = qm + k.T @ rm @ k
        p_new = control.lyap(a_cl.T, 0.5 * (weight + weight.T))
        p_new = 0.5 * (p_new + p_new.T)
        k = np.linalg.solve(rm, bm.T @ p_new)
        if np.all(np.isfinite(p)) and np.abs(p_new - p).max() <= tol * (1 + np.abs(p_new).max()):
            return RiccatiResult(CONVERGED, True, f"converged in {it} iterations", k, p_new, it)
        p = p_new
    return RiccatiResult(
        MAX_ITERATIONS,
        False,
        f"no convergence in {max_iterations} iterations",
        k,
        p,
        max_iterations,
    )


def linear_network(ocp: NetworkOCP) -> LQNetwork | None:
    """The LQNetwork of the problem when every agent is x' = A x + B u (with its cost form,
    weights, pinning and static leader), else None - also when the leader is where the agents
    cannot stay without effort ((A_i x_0 != 0): the Riccati/Nash references then do not apply.
    """
    leader_matrix = None
    if ocp.leader_model is not None:
        leader_matrix = ocp.leader_model.linear_matrix()
        if leader_matrix is None:  # a nonlinear leader: no LQ game
            return None
    a_list, b_list = [], []
    for agent in ocp.agents:
        x, _, f, g = agent.sympy_model()
        jac = f.jacobian(x)
        if jac.free_symbols or g.free_symbols or any(sympy.simplify(e) != 0 for e in f - jac * x):
            return None
        a_list.append(np.array(jac.evalf(), dtype=float))
        b_list.append(np.array(g.evalf(), dtype=float))
    try:
        return LQNetwork.build(
            a_list,
            b_list,
            ocp.links,
            q=list(ocp.q_agent) if ocp.form == "graphical_game" else dict(ocp.q),
            r=list(ocp.r),
            form=ocp.form,
            pinning=ocp.pinning,
            q_leader=ocp.q_leader,
            r_cross=dict(ocp.r_cross),
            leader=ocp.leader,
            leader_matrix=leader_matrix,
        )
    except DimensionError:  # the leader drives the tracking error: no finite LQ value
        return None
