"""MultiagentProblem: agents + network + costs + leader, the input of every job."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from optcoord.errors import SpecError
from optcoord.model.agents import AgentModel
from optcoord.model.expressions import Expression
from optcoord.model.leader import LeaderModel
from optcoord.model.network import SwitchingSequence

__all__ = ["COST_FORMS", "Cost", "MultiagentProblem"]

FloatArray = NDArray[np.float64]

COST_FORMS = ("report", "graphical_game")
"""``report``: cost (22); ``graphical_game``: the neighbourhood-error cost of Vamvoudakis, Lewis
& Hudas (2012), ``delta_i^T Q_i delta_i`` with ``delta_i = sum_j s_ij (x_i - x_j) + b_i0 (x_i -
x_0)``."""


@dataclass(frozen=True)
class Cost:
    """Per-agent costs of report (22).

    Attributes
    ----------
    link_weights : mapping (i, j) -> (n, n) ndarray
        ``Q_ij`` for every ordered link j -> i present in any matrix of the network
        (symmetric positive semidefinite).
    input_weights : tuple of (m_i, m_i) ndarray
        ``R_i`` per agent (symmetric positive definite).
    leader_weight : (n, n) ndarray
        ``Q_0`` of the leader term ``b_i0 (x_i - x_0)^T Q_0 (x_i - x_0)``: a uniform ``Q``, or
        the ``default`` of a per-link table, else the identity.
    form : ``report`` or ``graphical_game`` (:data:`COST_FORMS`)
    agent_weights : tuple of (n, n) ndarray
        ``graphical_game``: Q_i of the neighbourhood error (``link_weights`` is then empty).
    cross_weights : mapping (i, j) -> (m_j, m_j) ndarray
        R_ij: the weight of neighbour j's input in agent i's cost.
    """

    link_weights: Mapping[tuple[int, int], FloatArray]
    input_weights: tuple[FloatArray, ...]
    leader_weight: FloatArray | None = None
    form: str = "report"
    agent_weights: tuple[FloatArray, ...] = ()
    cross_weights: Mapping[tuple[int, int], FloatArray] = field(default_factory=dict)


@dataclass(frozen=True)
class MultiagentProblem:
    """Everything a problem file describes, validated.

    Attributes
    ----------
    network : SwitchingSequence
        The sensing/communication matrices with dwell times and delays.
    agents : tuple of AgentModel
        One model per agent (empty when the file describes only a network).
    initial : (N, n) ndarray or None
        Initial states, when the agents give them.
    policies : tuple of (tuple of Expression or None)
        Optional initial feedback policy per agent.
    multipliers : tuple of (tuple of Expression)
        Per agent, the functions h(x) that learning from a record multiplies its policy
        features by (for an input matrix that depends on the state); empty when none.
    cost : Cost or None
    pinning : (N,) ndarray or None
        ``b_i0 >= 0``: which agents see the leader, and how strongly.
    leader_signal : tuple of Expression or None
        The leader's trajectory x_0(t), one expression in t per state.
    leader_model : LeaderModel or None
        The leader's dynamics x_0' = f_0(x_0) and x_0(0) (``[leader_signal] f``), in place of a
        trajectory.
    window : int or None
        Default window for the completeness check.
    gains : mapping
        The validated ``[gains]`` table (settings of the sign-consensus synthesis).
    source : str
        Where the problem came from (a file path, or ``"<dict>"``).
    """

    network: SwitchingSequence
    agents: tuple[AgentModel, ...] = ()
    initial: FloatArray | None = None
    policies: tuple[tuple[Expression, ...] | None, ...] = ()
    multipliers: tuple[tuple[Expression, ...], ...] = ()
    cost: Cost | None = None
    pinning: FloatArray | None = None
    leader_signal: tuple[Expression, ...] | None = None
    leader_model: LeaderModel | None = None
    window: int | None = None
    gains: Mapping[str, Any] = field(default_factory=dict)
    source: str = "<dict>"

    @property
    def n_agents(self) -> int:
        """Number of agents N."""
        return self.network.n_agents

    def require_models(self, what: str) -> None:
        """Refuse a job that needs f and g when an agent's dynamics are unknown.

        Raises
        ------
        SpecError
            Naming the first such agent (``agents[i].model``) and ``what`` needs them.
        """
        for i, agent in enumerate(self.agents):
            if not agent.known:
                raise SpecError(
                    self.source,
                    f"agents[{i}].model",
                    f'{what} needs the agents\' f and g; this one is model = "unknown" '
                    "(only `optcoord pi --data`, learning from a record, works without them)",
                )
