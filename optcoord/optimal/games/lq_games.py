"""Linear-quadratic differential games: joint-policy costs, best responses, Nash equilibria.

One shared state z in R^nz, players i = 0..M-1 with inputs u_i in R^{m_i}, and::

    z' = A z + sum_i B_i u_i,      J_i = int  z^T M_i z + sum_j u_j^T R_ij u_j  dt,

with M_i symmetric positive semidefinite, R_ii positive definite and R_ij (j != i) positive
semidefinite.  Every multiagent problem of the package is one of these in suitable coordinates
(:mod:`optcoord.optimal.oracles.lq_oracles` builds them): the report's cost (22) on the stacked
agents, its pinned form in tracking-error coordinates z = X - 1 kron x_0, the graphical game of
Vamvoudakis, Lewis & Hudas (2012), and the shared-state multi-player game of Vamvoudakis &
Lewis (2011).

For joint linear policies u_j = -K_j z (full information), player i's best response to the
others is the LQR of (A - sum_{j != i} B_j K_j, B_i) with state weight
M_i + sum_{j != i} K_j^T R_ij K_j and input weight R_ii (python-control's ``care``); a Nash
equilibrium solves the N coupled Riccati equations

    A_i^T P_i + P_i A_i + M_i + sum_{j != i} K_j^T R_ij K_j - P_i B_i R_ii^{-1} B_i^T P_i = 0,
    K_i = R_ii^{-1} B_i^T P_i,      A_i = A - sum_{j != i} B_j K_j.

**Reduction.**  When a subspace C is invariant under the open loop, costs nothing and the
policies ignore it (the consensus subspace of leaderless identical agents), closed loops are
never Hurwitz on z; ``reduction`` is then an orthonormal basis T of C's orthogonal complement
and every equation is solved for delta = T^T z (exactly: C is invariant and cost-free).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, Protocol

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.errors import DimensionError
from optcoord.optimal.weights import check_weight
from optcoord.results import Result

__all__ = [
    "LQ_STATUSES",
    "JointCost",
    "LQGame",
    "NashResult",
    "RiccatiResult",
    "best_response",
    "joint_policy_cost",
    "nash_equilibrium",
    "stabilizing_start",
]

FloatArray = NDArray[np.float64]

LQ_STATUSES = ("converged", "max_iterations", "unstable", "not_stabilizable")
"""Statuses of the LQ solutions (:class:`RiccatiResult`, :class:`NashResult`,
:class:`JointCost`); only ``converged`` is a success."""
CONVERGED, MAX_ITERATIONS, UNSTABLE, NOT_STABILIZABLE = LQ_STATUSES


def _matrix(value: ArrayLike) -> FloatArray:
    return np.atleast_2d(np.asarray(value, dtype=np.float64))


@dataclass(frozen=True)
class LQGame:
    """``z' = A z + sum_i B_i u_i``; ``J_i = int z^T M_i z + sum_j u_j^T R_ij u_j dt``.

    Attributes
    ----------
    a : (nz, nz) ndarray
    b : tuple of (nz, m_i) ndarray
    m : tuple of (nz, nz) ndarray
        State weights M_i.
    r : tuple of tuple of (m_j, m_j) ndarray
        ``r[i][j]`` = R_ij, the weight of player j's input in player i's cost.
    reduction : (nz, k) ndarray or None
        Orthonormal T: solve for delta = T^T z (see the module docstring); None: z itself.
    """

    a: FloatArray
    b: tuple[FloatArray, ...]
    m: tuple[FloatArray, ...]
    r: tuple[tuple[FloatArray, ...], ...]
    reduction: FloatArray | None = None

    @classmethod
    def build(
        cls,
        a: ArrayLike,
        b: Sequence[ArrayLike],
        m: Sequence[ArrayLike],
        r: Sequence[Sequence[ArrayLike]],
        *,
        reduction: ArrayLike | None = None,
    ) -> LQGame:
        """Check the shapes and the definiteness of the weights.

        Raises
        ------
        DimensionError
            For shapes that do not fit, a weight that is not symmetric, an M_i or R_ij that is
            not positive semidefinite, or an R_ii that is not positive definite.
        """
        am = _matrix(a)
        nz = am.shape[0]
        bm = tuple(_matrix(x) for x in b)
        mm = tuple(_matrix(x) for x in m)
        if am.shape != (nz, nz) or any(x.shape[0] != nz for x in bm):
            raise DimensionError(f"a/b: expected A ({nz} x {nz}) and B_i ({nz} x m_i)")
        if len(mm) != len(bm) or any(x.shape != (nz, nz) for x in mm):
            raise DimensionError(f"m: expected {len(bm)} state weights of shape ({nz}, {nz})")
        if len(r) != len(bm) or any(len(row) != len(bm) for row in r):
            raise DimensionError(f"r: expected a {len(bm)} x {len(bm)} table of input weights")
        rm = tuple(tuple(_matrix(x) for x in row) for row in r)
        for i, row in enumerate(rm):
            check_weight(mm[i], f"m[{i}]", nz, definite=False)
            for j, w in enumerate(row):
                check_weight(w, f"r[{i}][{j}]", bm[j].shape[1], definite=i == j)
        t = None if reduction is None else _matrix(reduction)
        if t is not None and (t.shape[0] != nz or not np.allclose(t.T @ t, np.eye(t.shape[1]))):
            raise DimensionError(f"reduction: expected orthonormal columns of length {nz}")
        return cls(a=am, b=bm, m=mm, r=rm, reduction=t)

    @property
    def n_players(self) -> int:
        return len(self.b)

    @property
    def n_states(self) -> int:
        return int(self.a.shape[0])

    def basis(self) -> FloatArray:
        """T, or the identity when there is no reduction."""
        return self.reduction if self.reduction is not None else np.eye(self.n_states)

    def game(self) -> LQGame:
        """The game itself (an :class:`~optcoord.optimal.oracles.lq_oracles.LQNetwork` builds
        its own): the solvers accept either."""
        return self

    @property
    def width(self) -> int:
        """The columns of a feedback gain on z."""
        return int(self.a.shape[0])

    def coordinates(self, x: ArrayLike) -> FloatArray:
        """The game's coordinates of a state: the state itself."""
        return np.asarray(x, dtype=np.float64).ravel()

    def rest_point(self, size: int) -> FloatArray:
        """Where a policy is linearised to read its gain: the origin of the ``size`` states."""
        return np.zeros(size)

    def start_gains(self) -> list[FloatArray]:
        """The stabilising gains the Nash iteration starts from (:func:`stabilizing_start`)."""
        return stabilizing_start(self)


class _HasGame(Protocol):
    def game(self) -> LQGame: ...


def as_game(problem: LQGame | _HasGame) -> LQGame:
    """The game itself, or the game of an object that builds one (``LQNetwork.game``)."""
    return problem.game()


@dataclass(frozen=True)
class JointCost(Result):
    """Costs of a joint linear policy: ``J_i(z0) = z0^T P_i z0``.

    ``status`` is ``converged`` (the reduced closed loop is Hurwitz) or ``unstable``; ``p``
    then holds NaN matrices.
    """

    STATUSES: ClassVar[tuple[str, ...]] = LQ_STATUSES

    p: tuple[FloatArray, ...]
    spectral_abscissa: float

    def cost(self, i: int, z0: ArrayLike) -> float:
        """``J_i`` from the initial state z0 (in the game's coordinates)."""
        z = np.asarray(z0, dtype=np.float64).ravel()
        return float(z @ self.p[i] @ z)


def _gains(game: LQGame, gains: Sequence[ArrayLike], *, check_leak: bool) -> list[FloatArray]:
    ks = [_matrix(k) for k in gains]
    if len(ks) != game.n_players or any(
        k.shape != (b.shape[1], game.n_states) for k, b in zip(ks, game.b, strict=True)
    ):
        raise DimensionError(
            f"gains: expected {game.n_players} matrices K_i of shape (m_i, {game.n_states})"
        )
    if check_leak and game.reduction is not None:
        t = game.reduction
        leak = max(float(np.abs(k @ (np.eye(t.shape[0]) - t @ t.T)).max()) for k in ks)
        if leak > 1e-9 * (1 + max(float(np.abs(k).max()) for k in ks)):
            raise DimensionError(
                "gains: a policy acts on the consensus subspace (K_i 1 != 0); "
                "consensus policies use differences only"
            )
    return ks


def _others_weight(game: LQGame, i: int, ks: Sequence[FloatArray]) -> FloatArray:
    """``M_i + sum_{j != i} K_j^T R_ij K_j``."""
    w = game.m[i].copy()
    for j, k in enumerate(ks):
        if j != i:
            w += k.T @ game.r[i][j] @ k
    return w


def joint_policy_cost(game: LQGame | _HasGame, gains: Sequence[ArrayLike]) -> JointCost:
    """Exact costs of the joint policy ``u_i = -K_i z`` by Lyapunov equations (``lyap``).

    Parameters
    ----------
    gains : M arrays (m_i, nz)
        With a reduction they must annihilate its complement (use differences only).
    """
    g = as_game(game)
    ks = _gains(g, gains, check_leak=True)
    a_cl = g.a - sum((b @ k for b, k in zip(g.b, ks, strict=True)), np.zeros_like(g.a))
    t = g.basis()
    a_red = t.T @ a_cl @ t
    abscissa = float(np.linalg.eigvals(a_red).real.max()) if a_red.size else -np.inf
    if abscissa >= 0:
        nan = tuple(np.full_like(g.a, np.nan) for _ in ks)
        where = "in disagreement coordinates " if g.reduction is not None else ""
        message = f"closed loop not Hurwitz {where}(spectral abscissa {abscissa:.3g})"
        return JointCost(UNSTABLE, False, message, nan, abscissa)
    ps = []
    for i, k in enumerate(ks):
        weight = t.T @ (_others_weight(g, i, ks) + k.T @ g.r[i][i] @ k) @ t
        p_red = control.lyap(a_red.T, 0.5 * (weight + weight.T)) if a_red.size else weight
        ps.append(t @ (0.5 * (p_red + p_red.T)) @ t.T)
    return JointCost(CONVERGED, True, "costs from Lyapunov equations", tuple(ps), abscissa)


@dataclass(frozen=True)
class RiccatiResult(Result):
    """A best response ``u_i = -K z`` and its value ``z^T P z``."""

    STATUSES: ClassVar[tuple[str, ...]] = LQ_STATUSES

    k: FloatArray
    p: FloatArray
    iterations: int = 0


def best_response(game: LQGame | _HasGame, i: int, gains: Sequence[ArrayLike]) -> RiccatiResult:
    """Player i's optimal full-information policy with the others at their gains (``care``).

    ``gains[i]`` is ignored.  A pair that is not stabilisable (or a weight not detectable) is
    ``not_stabilizable``.
    """
    g = as_game(game)
    if len(gains) != g.n_players:
        raise DimensionError(f"gains: expected {g.n_players} matrices K_j")
    own = np.zeros((g.b[i].shape[1], g.n_states))
    ks = _gains(g, [own if j == i else k for j, k in enumerate(gains)], check_leak=False)
    a_i = g.a - sum((g.b[j] @ k for j, k in enumerate(ks) if j != i), np.zeros_like(g.a))
    t = g.basis()
    m = g.b[i].shape[1]
    if t.shape[1] == 0:  # nothing to steer: one agent and no leader
        return RiccatiResult(
            CONVERGED,
            True,
            f"agent {i}: no disagreement coordinates, the best response is u = 0",
            np.zeros((m, g.n_states)),
            np.zeros_like(g.a),
        )
    a_red, b_red = t.T @ a_i @ t, t.T @ g.b[i]
    q_red = t.T @ _others_weight(g, i, ks) @ t
    try:
        p_red, _, k_red = control.care(a_red, b_red, 0.5 * (q_red + q_red.T), g.r[i][i])
    except (ValueError, np.linalg.LinAlgError, control.ControlArgument) as exc:
        return RiccatiResult(
            NOT_STABILIZABLE,
            False,
            f"agent {i}: no stabilising Riccati solution ({exc})",
            np.full((m, g.n_states), np.nan),
            np.full_like(g.a, np.nan),
        )
    return RiccatiResult(
        CONVERGED,
        True,
        f"agent {i}: best response by care",
        np.asarray(k_red @ t.T),
        np.asarray(t @ p_red @ t.T),
    )


@dataclass(frozen=True)
class NashResult(Result):
    """A full-information Nash equilibrium of the players' LQ games."""

    STATUSES: ClassVar[tuple[str, ...]] = LQ_STATUSES

    gains: tuple[FloatArray, ...]
    values: tuple[FloatArray, ...]
    iterations: int
    history: tuple[float, ...]


def nash_equilibrium(
    game: LQGame | _HasGame,
    initial: Sequence[ArrayLike],
    *,
    tol: float = 1e-12,
    max_iterations: int = 500,
) -> NashResult:
    """The coupled Riccati equations solved by Gauss-Seidel best responses from ``initial``.

    Each sweep replaces K_i by player i's best response to the current others; it stops when
    a sweep changes no gain by more than ``tol`` (relative).  Non-convergence and unstable
    iterates are statuses; a converged sweep whose joint closed loop is not Hurwitz is not a
    success.
    """
    g = as_game(game)
    gains = [_matrix(k) for k in initial]
    history: list[float] = []
    for sweep in range(1, max_iterations + 1):
        change = 0.0
        for i in range(g.n_players):
            response = best_response(g, i, gains)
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
            scale = 1.0 + float(np.abs(response.k).max())
            change = max(change, float(np.abs(response.k - gains[i]).max()) / scale)
            gains[i] = response.k
        history.append(change)
        if change <= tol:
            cost = joint_policy_cost(g, gains)
            message = f"converged in {sweep} sweeps" + ("" if cost.success else f"; {cost.message}")
            status = CONVERGED if cost.success else UNSTABLE
            return NashResult(
                status, cost.success, message, tuple(gains), cost.p, sweep, tuple(history)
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


def stabilizing_start(game: LQGame | _HasGame) -> list[FloatArray]:
    """Gains from which the Nash iteration of a game starts: the joint LQR of all inputs with
    state weight I and input weight I (python-control's ``care``), split per player; it
    stabilises whenever (A, [B_1 ... B_M]) is stabilisable."""
    g = as_game(game)
    t = g.basis()
    b_all = np.hstack(g.b)
    _, _, k = control.care(t.T @ g.a @ t, t.T @ b_all, np.eye(t.shape[1]), np.eye(b_all.shape[1]))
    k_full = np.asarray(k) @ t.T
    sizes = np.cumsum([0, *(b.shape[1] for b in g.b)])
    return [k_full[sizes[i] : sizes[i + 1]] for i in range(g.n_players)]
