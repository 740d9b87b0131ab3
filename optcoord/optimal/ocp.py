"""The one interface behind which a network of agents and a shared-state game are the same
optimal-control problem.

Policy iteration, the residuals, learning from records, admissibility, the best responses and
the optimality checker read a problem through :class:`OptimalControlProblem` only:
:class:`~optcoord.optimal.network_ocp.NetworkOCP` (the agents of report (22), each with its own
state block of X) and :class:`~optcoord.optimal.games.game_ocp.GameOCP` (players sharing one
state X) both implement it, so no caller asks which of the two it holds.  "Agent" in the names
below is a player of a game.

The network state X stacks what the dynamics act on: the agents' states (and a moving leader's)
of a network, the one shared state of a game::

    X' = f(X) + sum_i G_i(X) u_i,     r_i(X, u) the running cost of agent (player) i.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar, Protocol

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from optcoord.model.records import Record

__all__ = ["OptimalControlProblem"]

FloatArray = NDArray[np.float64]
Inputs = Sequence[FloatArray] | None
"""Every agent's sampled inputs, when a cost weighs other agents' inputs."""


class OptimalControlProblem(Protocol):
    """What every solver of the optimal package reads of a problem.

    Attributes
    ----------
    kind : str
        ``"network"`` or ``"game"``: the noun of messages and of the plain data.
    shared_state : bool
        True when every agent's input moves the one shared state (a game): the learners then
        regress every agent on every input.
    n_agents, n_states, state_size : int
        Agents (players), states per agent (the shared state's size for a game) and the
        length of X.
    input_sizes : tuple of int
        m_i per agent.
    moving : bool
        Whether the leader has dynamics (its state is then the last block of X).
    leader : (n,) ndarray
        The static leader, x_0(0) of a moving one, the origin of a game.
    consensus_subspace : bool
        Whether the goal is consensus of leaderless agents (a subspace of equilibria rather
        than one point): admissibility then judges the disagreement dynamics.
    """

    kind: ClassVar[str]
    shared_state: ClassVar[bool]

    @property
    def n_agents(self) -> int: ...

    @property
    def n_states(self) -> int: ...

    @property
    def state_size(self) -> int: ...

    @property
    def input_sizes(self) -> tuple[int, ...]: ...

    @property
    def r(self) -> tuple[FloatArray, ...]: ...

    @property
    def moving(self) -> bool: ...

    @property
    def leader(self) -> FloatArray: ...

    @property
    def consensus_subspace(self) -> bool: ...

    def leader_state(self, x: ca.SX) -> ca.SX | ca.DM:
        """x_0 in X (a constant unless the leader moves)."""
        ...

    def network_state(self, initial: FloatArray) -> FloatArray:
        """X from the problem file's ``initial`` states."""
        ...

    def equilibrium(self) -> FloatArray:
        """X at the rest point admissibility linearises at."""
        ...

    def input_matrix(self, i: int, x: ca.SX) -> ca.SX:
        """G_i(X), state_size x m_i."""
        ...

    def dynamics(self, x: ca.SX, u: Sequence[ca.SX]) -> ca.SX:
        """X' for the inputs of every agent."""
        ...

    def running_cost(
        self, i: int, x: ca.SX, u_i: ca.SX, inputs: Sequence[ca.SX] | None = None
    ) -> ca.SX:
        """Agent i's running cost (``inputs``: every agent's, when others' inputs are weighed)."""
        ...

    def running_cost_samples(
        self, i: int, states: FloatArray, u_i: FloatArray, inputs: Inputs = None
    ) -> FloatArray:
        """:meth:`running_cost` at T samples of X -> (T,) (``inputs``: every agent's (T, m_j))."""
        ...

    def record_arrays(
        self, t: FloatArray, states: FloatArray, inputs: FloatArray
    ) -> dict[str, FloatArray]:
        """The arrays of a record (docs/records.md) from sampled X (T, state_size) and inputs
        (T, sum m_i)."""
        ...

    def record_samples(self, record: Record, min_samples: int) -> tuple[FloatArray, FloatArray]:
        """A record checked against the problem, as X (T, state_size) and the inputs per agent
        (T, N, m)."""
        ...

    def to_data(self) -> dict[str, Any]:
        """The problem as plain numbers and strings (what :mod:`verify.optimality` reads)."""
        ...
