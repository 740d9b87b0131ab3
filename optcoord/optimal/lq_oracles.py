"""Linear-quadratic oracles for the multiagent cost (22) (report Sec. 5.1).

Agents ``x_i' = A_i x_i + B_i u_i`` (x_i in R^n), joint linear policies ``u_i = -K_i X`` on the
stacked state X in R^{Nn}, and the costs of report (22)::

    J_i = int  sum_{j in N_i} (x_i - x_j)^T Q_ij (x_i - x_j) + u_i^T R_i u_i  dt
        = int  X^T M_i X + u_i^T R_i u_i  dt,     M_i = sum_j (e_i - e_j)(e_i - e_j)^T kron Q_ij.

**The consensus subspace.**  C = {1 kron v} costs nothing (M_i C = 0), and consensus policies
ignore it (K_i C = 0); for identical agents it is invariant, so closed loops are never Hurwitz
and the usual Lyapunov/Riccati equations in X are singular.  The oracles work instead in
*disagreement coordinates* ``delta = T^T X`` with T an orthonormal basis of the complement of C
(``T = W^T kron I_n``, W the (N-1) x N orthonormal rows orthogonal to 1).  Because C is invariant
and cost-free, the disagreement dynamics ``delta' = T^T A_cl T delta`` are exact, the cost is
``delta^T (T^T M_i T) delta``, and a Hurwitz ``T^T A_cl T`` is exactly "reaches consensus".
Nothing is regularised away.  When C is not invariant (heterogeneous A_i) the oracles use the
full coordinates and require a Hurwitz closed loop.

Riccati and Lyapunov equations are solved by python-control (``care``, ``lyap``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg as sla
import sympy
from numpy.typing import ArrayLike, NDArray

from optcoord.errors import DimensionError
from optcoord.optimal.network_ocp import NetworkOCP

__all__ = [
    "LQ_STATUSES",
    "JointCost",
    "LQNetwork",
    "NashResult",
    "RiccatiResult",
    "best_response",
    "joint_policy_cost",
    "kleinman",
    "linear_network",
    "nash_equilibrium",
]

FloatArray = NDArray[np.float64]

CONVERGED, MAX_ITERATIONS, UNSTABLE, NOT_STABILIZABLE = (
    "converged",
    "max_iterations",
    "unstable",
    "not_stabilizable",
)
LQ_STATUSES = (CONVERGED, MAX_ITERATIONS, UNSTABLE, NOT_STABILIZABLE)


@dataclass(frozen=True)
class LQNetwork:
    """Linear agents with the link weights of report (22).

    Attributes
    ----------
    a : tuple of (n, n) ndarray
    b : tuple of (n, m_i) ndarray
    q : dict (i, j) -> (n, n) ndarray
        ``Q_ij`` for every link j -> i.
    r : tuple of (m_i, m_i) ndarray
    """

    a: tuple[FloatArray, ...]
    b: tuple[FloatArray, ...]
    q: dict[tuple[int, int], FloatArray]
    r: tuple[FloatArray, ...]

    @classmethod
    def build(
        cls,
        a: Sequence[ArrayLike],
        b: Sequence[ArrayLike],
        links: ArrayLike,
        q: ArrayLike | dict[tuple[int, int], ArrayLike] = 1.0,
        r: float | ArrayLike | list[ArrayLike] = 1.0,
    ) -> LQNetwork:
        """From per-agent (A_i, B_i), a 0/1 matrix S of links and weights.

        ``q`` is one number or n x n matrix for every link, or a dict per link; ``r`` one number
        or matrix for every agent, or a sequence per agent.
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
        s = np.asarray(links)
        big_n = len(am)
        if s.shape != (big_n, big_n):
            raise DimensionError(f"links: expected a {big_n} x {big_n} matrix, got {s.shape}")
        pairs = [(int(i), int(j)) for i, j in np.argwhere(s != 0) if i != j]
        if isinstance(q, dict):
            qd = {k: np.atleast_2d(np.asarray(v, dtype=np.float64)) for k, v in q.items()}
        else:
            qm = np.asarray(q, dtype=np.float64)
            qd = {p: (qm * np.eye(n) if qm.ndim == 0 else qm) for p in pairs}
        if sorted(qd) != sorted(pairs):
            raise DimensionError("q: expected one weight per link of `links`")
        if isinstance(r, (list, tuple)):  # one weight per agent
            if len(r) != big_n:
                raise DimensionError(f"r: expected {big_n} weights (one per agent), got {len(r)}")
            rs = tuple(np.atleast_2d(np.asarray(x, dtype=np.float64)) for x in r)
        else:  # one number or one matrix for every agent
            rr = np.asarray(r, dtype=np.float64)
            rs = tuple(rr * np.eye(x.shape[1]) if rr.ndim == 0 else rr for x in bm)
        return cls(a=am, b=bm, q=qd, r=rs)

    @property
    def n_agents(self) -> int:
        return len(self.a)

    @property
    def n_states(self) -> int:
        return int(self.a[0].shape[0])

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
        """``M_i`` with ``X^T M_i X = sum_j (x_i - x_j)^T Q_ij (x_i - x_j)``."""
        n, big_n = self.n_states, self.n_agents
        m = np.zeros((n * big_n, n * big_n))
        for (l, j), q in self.q.items():
            if l == i:
                d = np.zeros(big_n)
                d[i], d[j] = 1.0, -1.0
                m += np.kron(np.outer(d, d), q)
        return m

    def disagreement_basis(self) -> FloatArray | None:
        """T (Nn x (N-1)n) orthonormal, orthogonal to the consensus subspace; None when that
        subspace is not invariant under the open loop (heterogeneous A_i)."""
        if any(not np.allclose(x, self.a[0], rtol=0, atol=1e-14) for x in self.a):
            return None
        big_n, n = self.n_agents, self.n_states
        w = sla.null_space(np.ones((1, big_n))).T  # (N-1) x N, orthonormal rows
        return np.asarray(np.kron(w.T, np.eye(n)), dtype=np.float64)


@dataclass(frozen=True)
class JointCost:
    """Costs of a joint linear policy: ``J_i(X0) = X0^T P_i X0``.

    ``status`` is ``converged`` (the disagreement, or full, closed loop is Hurwitz) or
    ``unstable``; ``p`` then holds NaN matrices.
    """

    status: str
    success: bool
    message: str
    p: tuple[FloatArray, ...]
    spectral_abscissa: float

    def cost(self, i: int, x0: ArrayLike) -> float:
        """``J_i`` from the stacked initial state."""
        x = np.asarray(x0, dtype=np.float64).ravel()
        return float(x @ self.p[i] @ x)


def _reduce(net: LQNetwork, a_cl: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(T, T^T A_cl T), with T the identity when consensus is not invariant."""
    t = net.disagreement_basis()
    if t is None:
        t = np.eye(a_cl.shape[0])
    return t, t.T @ a_cl @ t


def joint_policy_cost(net: LQNetwork, gains: Sequence[ArrayLike]) -> JointCost:
    """Exact costs of the joint policy ``u_i = -K_i X`` by Lyapunov equations.

    Parameters
    ----------
    gains : N arrays (m_i, Nn)
        ``K_i``; with identical agents they must annihilate the consensus subspace
        (``K_i (1 kron v) = 0``: the policy uses differences only).
    """
    a_full, b_full = net.stacked()
    ks = [np.atleast_2d(np.asarray(k, dtype=np.float64)) for k in gains]
    if len(ks) != net.n_agents or any(
        k.shape != (b.shape[1], a_full.shape[0]) for k, b in zip(ks, b_full, strict=True)
    ):
        raise DimensionError(
            f"gains: expected {net.n_agents} matrices K_i of shape (m_i, {a_full.shape[0]})"
        )
    a_cl = a_full - sum(b @ k for b, k in zip(b_full, ks, strict=True))
    t, a_red = _reduce(net, a_cl)
    if t.shape[1] < t.shape[0]:
        leak = max(float(np.abs(k @ (np.eye(t.shape[0]) - t @ t.T)).max()) for k in ks)
        if leak > 1e-9 * (1 + max(float(np.abs(k).max()) for k in ks)):
            raise DimensionError(
                "gains: a policy acts on the consensus subspace (K_i 1 != 0); "
                "consensus policies use differences only"
            )
    abscissa = float(np.linalg.eigvals(a_red).real.max())
    if abscissa >= 0:
        nan = tuple(np.full_like(a_full, np.nan) for _ in ks)
        return JointCost(
            UNSTABLE,
            False,
            f"closed loop not Hurwitz in disagreement "
            f"coordinates (spectral abscissa {abscissa:.3g})",
            nan,
            abscissa,
        )
    ps = []
    for i, (k, r) in enumerate(zip(ks, net.r, strict=True)):
        weight = t.T @ (net.state_weight(i) + k.T @ r @ k) @ t
        p_red = control.lyap(a_red.T, 0.5 * (weight + weight.T))
        ps.append(t @ (0.5 * (p_red + p_red.T)) @ t.T)
    return JointCost(CONVERGED, True, "costs from Lyapunov equations", tuple(ps), abscissa)


@dataclass(frozen=True)
class RiccatiResult:
    """A best response ``u_i = -K X`` and its value ``X^T P X``."""

    status: str
    success: bool
    message: str
    k: FloatArray
    p: FloatArray
    iterations: int = 0


def best_response(net: LQNetwork, i: int, gains: Sequence[ArrayLike]) -> RiccatiResult:
    """Agent i's optimal full-information policy with the others at their gains (Riccati).

    ``gains[i]`` is ignored.  Solved in disagreement coordinates by python-control's ``care``;
    a pair that is not stabilisable (or a weight not detectable) is ``not_stabilizable``.
    """
    a_full, b_full = net.stacked()
    others = sum(
        b @ np.atleast_2d(np.asarray(k, float))
        for j, (b, k) in enumerate(zip(b_full, gains, strict=True))
        if j != i
    )
    a_i = a_full - others
    t, a_red = _reduce(net, a_i)
    b_red = t.T @ b_full[i]
    q_red = t.T @ net.state_weight(i) @ t
    if t.shape[1] == 0:  # one agent and no leader: no disagreement, no cost to lower
        m = b_full[i].shape[1]
        return RiccatiResult(
            CONVERGED,
            True,
            f"agent {i}: no disagreement coordinates, the best response is u = 0",
            np.zeros((m, a_full.shape[0])),
            np.zeros_like(a_full),
        )
    try:
        p_red, _, k_red = control.care(a_red, b_red, 0.5 * (q_red + q_red.T), net.r[i])
    except (ValueError, np.linalg.LinAlgError, control.ControlArgument) as exc:
        nan = np.full((b_red.shape[1], a_full.shape[0]), np.nan)
        return RiccatiResult(
            NOT_STABILIZABLE,
            False,
            f"agent {i}: no stabilising Riccati solution ({exc})",
            nan,
            np.full_like(a_full, np.nan),
        )
    return RiccatiResult(
        CONVERGED,
        True,
        f"agent {i}: best response by care",
        np.asarray(k_red @ t.T),
        np.asarray(t @ p_red @ t.T),
    )


@dataclass(frozen=True)
class NashResult:
    """A full-information Nash equilibrium of the N agents' LQ games."""

    status: str
    success: bool
    message: str
    gains: tuple[FloatArray, ...]
    values: tuple[FloatArray, ...]
    iterations: int
    history: tuple[float, ...]


def nash_equilibrium(
    net: LQNetwork, initial: Sequence[ArrayLike], *, tol: float = 1e-12, max_iterations: int = 500
) -> NashResult:
    """Coupled Riccati equations solved by Gauss-Seidel best responses from ``initial`` gains.

    Each sweep replaces K_i by agent i's best response to the current others; it stops when a
    sweep changes no gain by more than ``tol`` (relative).  Non-convergence and unstable
    iterates are statuses.
    """
    gains = [np.atleast_2d(np.asarray(k, dtype=np.float64)) for k in initial]
    history: list[float] = []
    for sweep in range(1, max_iterations + 1):
        change = 0.0
        for i in range(net.n_agents):
            response = best_response(net, i, gains)
            if not response.success:
                return NashResult(
                    response.status,
                    False,
                    response.message,
                    tuple(gains),
                    (),
                    sweep,
                    tuple(history),
                )
            change = max(
                change,
                float(np.abs(response.k - gains[i]).max())
                / (1.0 + float(np.abs(response.k).max())),
            )
            gains[i] = response.k
        history.append(change)
        if change <= tol:
            cost = joint_policy_cost(net, gains)
            return NashResult(
                CONVERGED,
                cost.success,
                f"converged in {sweep} sweeps",
                tuple(gains),
                cost.p,
                sweep,
                tuple(history),
            )
    return NashResult(
        MAX_ITERATIONS,
        False,
        f"no convergence in {max_iterations} sweeps (last change {history[-1]:.3g})",
        tuple(gains),
        (),
        max_iterations,
        tuple(history),
    )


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
    """The LQNetwork of the problem when every agent is x' = A x + B u with no leader, else
    None (the Riccati/Nash references then do not apply)."""
    if ocp.pinning.any():
        return None
    a_list, b_list = [], []
    for agent in ocp.agents:
        x, _, f, g = agent.sympy_model()
        jac = f.jacobian(x)
        if jac.free_symbols or g.free_symbols or any(sympy.simplify(e) != 0 for e in f - jac * x):
            return None
        a_list.append(np.array(jac.evalf(), dtype=float))
        b_list.append(np.array(g.evalf(), dtype=float))
    links = ocp.links.astype(int) + np.eye(ocp.n_agents, dtype=int)
    return LQNetwork.build(a_list, b_list, links, q=dict(ocp.q), r=list(ocp.r))
