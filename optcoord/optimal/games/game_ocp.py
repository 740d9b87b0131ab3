"""The shared-state game as an optimal-control problem per player.

:class:`GameOCP` gives the residuals, policy iteration, collocation best responses and the
optimality report what :class:`~optcoord.optimal.network_ocp.NetworkOCP` gives them for a
network - players in place of agents, one shared state X = x (``state_size`` = n)::

    X' = f(X) + sum_k g_k(X) u_k,     r_k = X^T Q_k X + sum_j u_j^T R_kj u_j,

and player k's minimising control ``u_k* = -1/2 R_kk^{-1} g_k(X)^T dV_k/dX`` (the coupled HJ
equations of Vamvoudakis & Lewis, Automatica 2011).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from optcoord.errors import DimensionError
from optcoord.model.game import GameProblem
from optcoord.model.records import Record

__all__ = ["GameOCP"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class GameOCP:
    """Players on one state (see the module docstring).

    Attributes
    ----------
    game : GameProblem
    """

    game: GameProblem

    kind: ClassVar[str] = "game"
    shared_state: ClassVar[bool] = True

    @property
    def n_agents(self) -> int:
        """The number of players (the name the shared machinery uses)."""
        return self.game.n_players

    @property
    def n_states(self) -> int:
        return self.game.n_states

    @property
    def state_size(self) -> int:
        return self.game.n_states

    @property
    def input_sizes(self) -> tuple[int, ...]:
        return tuple(p.n_inputs for p in self.game.players)

    @property
    def r(self) -> tuple[FloatArray, ...]:
        """R_kk, the weight of each player's own input."""
        return tuple(p.r[k] for k, p in enumerate(self.game.players))

    @property
    def moving(self) -> bool:
        return False

    @property
    def consensus_subspace(self) -> bool:
        """A game's rest point is one point, the origin."""
        return False

    def equilibrium(self) -> FloatArray:
        """The origin of the shared state."""
        return np.zeros(self.state_size)

    def record_arrays(
        self, t: FloatArray, states: FloatArray, inputs: FloatArray
    ) -> dict[str, FloatArray]:
        """A game's record has one "agent", the shared state (T, 1, n), with every player's
        inputs side by side (T, 1, m_1 + ... + m_M)."""
        return {"t": t, "x": states[:, None, :], "u": inputs[:, None, :]}

    def record_samples(self, record: Record, min_samples: int) -> tuple[FloatArray, FloatArray]:
        """The record (one agent: the shared state, with every player's inputs) checked against
        the game, as X (T, n) and the inputs per player (T, M, m); the players' inputs must be
        of one size."""
        sizes = self.input_sizes
        if len(set(sizes)) != 1:
            raise DimensionError(
                f"learning a game from a record needs the players' inputs of one size, got {sizes}"
            )
        record.check_against(
            n_agents=1,
            n_states=self.n_states,
            n_inputs=sum(sizes),
            leader=False,
            min_samples=min_samples,
        )
        size = record.t.size
        return record.x.reshape(size, self.n_states), record.u.reshape(size, len(sizes), sizes[0])

    def to_data(self) -> dict[str, Any]:
        """The game as plain data: ``game`` with ``state``, ``f``, ``params`` and ``players``
        (each ``g`` strings, ``q`` (n, n), ``r`` the list of R_kj)."""
        game = self.game
        return {
            "game": {
                "state": list(game.state),
                "f": [e.text for e in game.f],
                "params": {k: float(v) for k, v in game.params.items()},
                "players": [
                    {
                        "g": [[e.text for e in row] for row in p.g],
                        "q": np.asarray(p.q, dtype=np.float64),
                        "r": [np.asarray(w, dtype=np.float64) for w in p.r],
                    }
                    for p in game.players
                ],
            }
        }

    @property
    def leader(self) -> FloatArray:
        """A game has no leader: the origin (its bases have no leader variables)."""
        return np.zeros(self.n_states)

    def leader_state(self, x: ca.SX) -> ca.DM:
        """A game has no leader; its bases have no leader variables."""
        return ca.DM.zeros(self.n_states)

    def network_state(self, initial: FloatArray) -> FloatArray:
        x = np.asarray(initial, dtype=np.float64).ravel()
        if x.size != self.n_states:
            raise DimensionError(f"initial state: expected {self.n_states} numbers")
        return x

    def input_matrix(self, k: int, x: ca.SX) -> ca.SX:
        """g_k(X), n x m_k."""
        return self.game.casadi_functions()[1][k](x)

    def dynamics(self, x: ca.SX, u: Sequence[ca.SX]) -> ca.SX:
        """``f(X) + sum_k g_k(X) u_k``."""
        f, gs = self.game.casadi_functions()
        out = f(x)
        for g, uk in zip(gs, u, strict=True):
            out = out + g(x) @ uk
        return out

    def running_cost(
        self, k: int, x: ca.SX, u_k: ca.SX, inputs: Sequence[ca.SX] | None = None
    ) -> ca.SX:
        """``X^T Q_k X + u_k^T R_kk u_k + sum_{j != k} u_j^T R_kj u_j`` (``inputs``: every
        player's, needed when some R_kj with j != k is nonzero)."""
        player = self.game.players[k]
        cost = ca.mtimes([x.T, ca.DM(player.q), x]) + ca.mtimes([u_k.T, ca.DM(player.r[k]), u_k])
        for j, w in enumerate(player.r):
            if j != k and np.any(w):
                if inputs is None:
                    raise DimensionError(f"player {k}'s cost weighs other inputs: give `inputs`")
                cost += ca.mtimes([inputs[j].T, ca.DM(w), inputs[j]])
        return cost

    def running_cost_samples(
        self,
        k: int,
        states: FloatArray,
        u_k: FloatArray,
        inputs: Sequence[FloatArray] | None = None,
    ) -> FloatArray:
        """:meth:`running_cost` at T samples: states (T, n), inputs (T, m_k) -> (T,)."""
        player = self.game.players[k]
        x = np.asarray(states, dtype=np.float64)
        cost = np.einsum("tn,nk,tk->t", x, player.q, x)
        cost += np.einsum("tm,mk,tk->t", u_k, player.r[k], u_k)
        for j, w in enumerate(player.r):
            if j != k and np.any(w):
                if inputs is None:
                    raise DimensionError(f"player {k}'s cost weighs other inputs: give `inputs`")
                cost += np.einsum("tm,mk,tk->t", inputs[j], w, inputs[j])
        return np.asarray(cost, dtype=np.float64)

    def policy_functions(self) -> list[ca.Function] | None:
        """The players' ``policy`` as CasADi Functions of X; None if any is absent."""
        if any(p.policy is None for p in self.game.players):
            return None
        x = ca.SX.sym("X", self.n_states)
        table: dict[str, object] = {s: x[i] for i, s in enumerate(self.game.state)}
        table.update({k: ca.DM(v) for k, v in self.game.params.items()})
        return [
            ca.Function(f"u{k}", [x], [ca.vertcat(*[e.to_casadi(table) for e in p.policy or ()])])
            for k, p in enumerate(self.game.players)
        ]
