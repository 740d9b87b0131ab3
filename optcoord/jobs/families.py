"""The two families of optimal-control problem files behind one interface for the jobs.

A problem file describes a network of agents (:class:`~optcoord.model.problem.MultiagentProblem`:
``[[agents]]``, a topology, ``[cost]``, a leader) or a shared-state game
(:class:`~optcoord.model.game.GameProblem`: a ``[game]`` table of players on one state).  What
differs between the two - their limits, the models they need, their value bases, their
default admissible policies, how a record's inputs are read, their LQ reference - is a method
of :class:`NetworkFamily` or :class:`GameFamily`; the jobs ask :func:`family` for the one of a
problem and never test its type themselves.  Everything downstream (policy iteration, the
learners, the references, the checker) reads the problem's
:class:`~optcoord.optimal.ocp.OptimalControlProblem`.

A game's players each get one value basis over the whole state, the file's ``policy`` or a
default admissible ``u_k = -c g_k(x)^T x``, and - when f is linear and every g_k constant -
the coupled-Riccati Nash equilibrium as the LQ reference (Vamvoudakis & Lewis, Automatica
2011).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Protocol

import casadi as ca
import numpy as np
import sympy

from optcoord import limits
from optcoord.errors import SpecError
from optcoord.io.records import RecordFile, read_record
from optcoord.model.game import GameProblem
from optcoord.model.problem import MultiagentProblem
from optcoord.model.records import Record
from optcoord.optimal.bases import BASES, GAME_BASES, Basis, game_basis, make_basis
from optcoord.optimal.games.game_ocp import GameOCP
from optcoord.optimal.games.lq_games import LQGame
from optcoord.optimal.model_based.admissibility import default_game_policies, default_policies
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.ocp import OptimalControlProblem
from optcoord.optimal.oracles.lq_oracles import LQNetwork, linear_network
from optcoord.optimal.residuals import Residuals

__all__ = [
    "GAME",
    "NETWORK",
    "Family",
    "GameFamily",
    "LearningSetup",
    "NetworkFamily",
    "PIPlan",
    "ProblemFile",
    "RecordSource",
    "family",
]

ProblemFile = MultiagentProblem | GameProblem
"""A problem file of either family, as :func:`optcoord.io.problem_file.load_problem` reads it."""

RecordSource = str | Path | RecordFile
"""A record: its path, or a robot log with its mapping file."""

Policies = list[ca.Function]


@dataclass(frozen=True)
class PIPlan:
    """What policy iteration needs, built and checked before iterating: the problem's OCP, one
    value basis per agent and the initial policies (``None``, with the reason in ``origin``,
    when there is no admissible one)."""

    ocp: OptimalControlProblem
    bases: tuple[Basis, ...]
    policies: Policies | None
    origin: str


@dataclass(frozen=True)
class LearningSetup:
    """What learning from a record needs, checked before any work: the OCP, the record, the
    bases, the admissible initial (target) policies, where they came from, and per agent the
    extra regressors (``multipliers``) that let g^T dV/dx be represented when g depends on the
    state."""

    ocp: OptimalControlProblem
    record: Record
    bases: list[Basis]
    policies: Policies
    origin: str
    multipliers: list[list[sympy.Expr]]


class Family(Protocol):
    """What the jobs ask of a problem file's family (see the module docstring)."""

    noun: ClassVar[str]
    """``network`` or ``game``, for messages."""
    players: ClassVar[bool]
    """True for a game: its pi.json lists ``players`` rather than ``agents``."""
    algorithms: ClassVar[tuple[str, ...]]
    """The algorithms of ``pi --data``."""

    def require_record_size(self, problem: Any, samples: float) -> None:
        """The size limits of a record of ``samples`` samples of the problem's closed loop."""
        ...

    def controlled(self, problem: Any, what: str) -> tuple[OptimalControlProblem, Policies, str]:
        """The OCP and its admissible initial policies for ``what`` simulates the closed loop."""
        ...

    def prepare_pi(self, problem: Any, basis: str, information: str = "neighbours") -> PIPlan:
        """The OCP, the named value bases (over each agent's neighbourhood, or with
        ``information`` ``full`` over every agent) and the initial policies, checked."""
        ...

    def learning_setup(
        self, problem: Any, source: RecordSource, basis: str, information: str
    ) -> LearningSetup:
        """What off-policy learning from the record needs, checked (``information`` as in
        :meth:`prepare_pi`)."""
        ...

    def require_comparable(self, problem: Any, data: str | None) -> None:
        """What the optimality comparison needs (initial states; the model with ``data``)."""
        ...

    def comparison_start(
        self, problem: Any
    ) -> tuple[OptimalControlProblem, np.ndarray, LQNetwork | LQGame | None]:
        """The OCP, the initial network state and the LQ reference (None unless linear)."""
        ...


def family(problem: ProblemFile) -> Family:
    """The family of a problem file: :class:`GameFamily` for a ``[game]``, else
    :class:`NetworkFamily`."""
    return GAME if isinstance(problem, GameProblem) else NETWORK


def _require_policies(source: str, key: str, policies: Policies | None, origin: str) -> Policies:
    if policies is None:
        raise SpecError(source, key, f"no admissible policy: {origin}")
    return policies


class NetworkFamily:
    """Agents on a topology with the costs of report (22) and a leader."""

    noun: ClassVar[str] = "network"
    players: ClassVar[bool] = False
    algorithms: ClassVar[tuple[str, ...]] = (
        "off-policy",
        "on-policy",
        "output-error",
        "q-learning",
    )

    def require_record_size(self, problem: MultiagentProblem, samples: float) -> None:
        limits.require("dense_agents", problem.n_agents, "agents for a recorded closed loop")
        values = samples * problem.n_agents * problem.agents[0].n_states if problem.agents else 0
        limits.require("states", values, "state values of the record")

    def controlled(self, problem: MultiagentProblem, what: str) -> tuple[NetworkOCP, Policies, str]:
        limits.require("dense_agents", problem.n_agents, f"agents for {what}")
        problem.require_models(what)
        ocp = NetworkOCP.from_problem(problem)
        policies, origin = self.initial_policies(problem, ocp)
        return ocp, _require_policies(problem.source, "agents.policy", policies, origin), origin

    def prepare_pi(
        self, problem: MultiagentProblem, basis: str, information: str = "neighbours"
    ) -> PIPlan:
        if basis not in BASES:
            raise SpecError(problem.source, "--basis", f"expected one of {', '.join(BASES)}")
        limits.require("dense_agents", problem.n_agents, "agents for policy iteration")
        problem.require_models("policy iteration from the model (without --data)")
        ocp = NetworkOCP.from_problem(problem)
        policies, origin = self.initial_policies(problem, ocp)
        return PIPlan(ocp, self.value_bases(ocp, basis, information), policies, origin)

    @staticmethod
    def value_bases(
        ocp: NetworkOCP, basis: str, information: str = "neighbours"
    ) -> tuple[Basis, ...]:
        """One value basis of the named kind per agent, over its neighbourhood (or, with
        ``information`` ``full``, every other agent) and, in a network with a leader, its
        difference to the leader (see ``make_basis``)."""
        led = bool(ocp.pinning.any())
        everyone = range(ocp.n_agents)
        seen = [
            ocp.neighbours(i) if information == "neighbours" else [j for j in everyone if j != i]
            for i in everyone
        ]
        return tuple(
            make_basis(basis, i, seen[i], ocp.n_states, pinned=float(ocp.pinning[i]), leader=led)
            for i in everyone
        )

    @staticmethod
    def initial_policies(
        problem: MultiagentProblem, ocp: NetworkOCP
    ) -> tuple[Policies | None, str]:
        """The file's `policy`, else the default admissible consensus feedback (it needs f and
        g); ``None`` with the reason when there is none."""
        policies = ocp.policy_functions(problem)
        if policies is not None:
            return policies, "the problem file's `policy`"
        return default_policies(ocp)

    def learning_setup(
        self, problem: MultiagentProblem, source: RecordSource, basis: str, information: str
    ) -> LearningSetup:
        """The basis name, the size limit, the OCP, the record (its leader static like the
        problem's), the bases and the initial policies; the agents' f and g are needed only
        when the file gives no ``policy``."""
        if basis not in BASES:
            raise SpecError(problem.source, "--basis", f"expected one of {', '.join(BASES)}")
        limits.require("dense_agents", problem.n_agents, "agents for policy iteration")
        ocp = NetworkOCP.from_problem(problem)
        record = read_record(source)
        _require_static_leader(ocp, record)
        if ocp.policy_functions(problem) is None and not all(a.known for a in problem.agents):
            raise SpecError(
                problem.source,
                "agents.policy",
                "give every agent an admissible `policy`: without f and g none can be chosen",
            )
        policies, origin = self.initial_policies(problem, ocp)
        policies = _require_policies(problem.source, "agents.policy", policies, origin)
        extra = [_in_basis_symbols(problem, i) for i in range(ocp.n_agents)]
        bases = list(self.value_bases(ocp, basis, information))
        return LearningSetup(ocp, record, bases, policies, origin, extra)

    def require_comparable(self, problem: MultiagentProblem, data: str | None) -> None:
        if problem.initial is None:
            raise SpecError(
                problem.source, "agents", "the optimality report needs `initial` states"
            )
        if data is not None:
            problem.require_models("the comparison with the best response (collocation, Riccati)")

    def comparison_start(
        self, problem: MultiagentProblem
    ) -> tuple[NetworkOCP, np.ndarray, LQNetwork | None]:
        ocp = NetworkOCP.from_problem(problem)
        assert problem.initial is not None  # require_comparable
        return ocp, ocp.network_state(problem.initial), linear_network(ocp)


def _require_static_leader(ocp: NetworkOCP, record: Record) -> None:
    """A static leader of the problem must be static in the record too."""
    if ocp.pinning.any() and record.leader is not None and not ocp.moving:
        moved = np.abs(record.leader - ocp.leader).max()
        if moved > 1e-9 * (1.0 + float(np.abs(ocp.leader).max())):
            raise SpecError(
                record.source,
                "x0",
                f"the problem's leader is static at {ocp.leader.tolist()}; the record's moves "
                f"(by up to {moved:.3g})",
            )


def _in_basis_symbols(problem: MultiagentProblem, i: int) -> list[sympy.Expr]:
    """Agent i's ``multipliers`` in the symbols of the bases: its own state names are
    ``x{i}_{k}``, ``name[j]`` is ``x{j}_{k}``."""
    if not problem.multipliers or not problem.multipliers[i]:
        return []
    agent = problem.agents[i]
    table: dict[str, Any] = {k: sympy.Float(v) for k, v in agent.params.items()}
    for k, name in enumerate(agent.state):
        table[name] = sympy.Symbol(f"x{i}_{k}", real=True)
        for j in range(problem.n_agents):
            table[f"{name}[{j}]"] = sympy.Symbol(f"x{j}_{k}", real=True)
    return [e.to_sympy(table) for e in problem.multipliers[i]]


class GameFamily:
    """Players on one shared state (a ``[game]`` file)."""

    noun: ClassVar[str] = "game"
    players: ClassVar[bool] = True
    algorithms: ClassVar[tuple[str, ...]] = ("off-policy",)

    def require_record_size(self, problem: GameProblem, samples: float) -> None:
        limits.require("states", samples * problem.n_states, "state values of the record")

    def controlled(self, problem: GameProblem, what: str) -> tuple[GameOCP, Policies, str]:
        ocp = GameOCP(problem)
        policies, origin = self.initial_policies(problem, ocp)
        return ocp, _require_policies(problem.source, "game.players", policies, origin), origin

    def prepare_pi(
        self, problem: GameProblem, basis: str, information: str = "neighbours"
    ) -> PIPlan:
        """Every player's basis is over the whole shared state, whatever ``information``."""
        ocp = GameOCP(problem)
        bases = self.value_bases(problem, basis)
        policies, origin = self.initial_policies(problem, ocp, bases)
        return PIPlan(ocp, tuple(bases), policies, origin)

    @staticmethod
    def value_bases(game: GameProblem, basis: str = "quadratic") -> list[Basis]:
        """One value basis of the named kind per player, over the whole state."""
        if basis not in GAME_BASES:
            raise SpecError(
                game.source, "--basis", f"a game's players use one of {', '.join(GAME_BASES)}"
            )
        return [game_basis(basis, k, game.state) for k in range(game.n_players)]

    def initial_policies(
        self, game: GameProblem, ocp: GameOCP, bases: list[Basis] | None = None
    ) -> tuple[Policies | None, str]:
        """The players' ``policy`` from the file, else the default admissible one; ``None``
        with the reason when there is none."""
        policies = ocp.policy_functions()
        if policies is not None:
            return policies, "the problem file's `policy`"
        return default_game_policies(ocp, Residuals(ocp, bases or self.value_bases(game)))

    def learning_setup(
        self, problem: GameProblem, source: RecordSource, basis: str, information: str
    ) -> LearningSetup:
        """Neither f nor any g_k is read, only the costs; every player's ``multipliers`` go into
        every regression."""
        ocp = GameOCP(problem)
        bases = self.value_bases(problem, basis)
        policies, origin = self.initial_policies(problem, ocp, bases)
        policies = _require_policies(problem.source, "game.players", policies, origin)
        record = read_record(source)
        x, _, _ = problem.sympy_model()
        table: dict[str, Any] = {s: x[k] for k, s in enumerate(problem.state)}
        table.update({k: sympy.Float(v) for k, v in problem.params.items()})
        extra = [e.to_sympy(table) for p in problem.players for e in p.multipliers]
        return LearningSetup(ocp, record, bases, policies, origin, [extra] * problem.n_players)

    def require_comparable(self, problem: GameProblem, data: str | None) -> None:
        if problem.initial is None:
            raise SpecError(
                problem.source, "game.initial", "the optimality report needs the initial state"
            )
        if data is not None:
            raise SpecError("command line", "--data", "a game is compared from its model only")

    def comparison_start(self, problem: GameProblem) -> tuple[GameOCP, np.ndarray, LQGame | None]:
        ocp = GameOCP(problem)
        return ocp, np.asarray(problem.initial, dtype=np.float64), linear_game(ocp)


def linear_game(ocp: GameOCP) -> LQGame | None:
    """The LQ game when f(x) = A x and every g_k is constant (checked by sympy), else None."""
    x, f, gs = ocp.game.sympy_model()
    jac = f.jacobian(x)
    if jac.free_symbols or any(g.free_symbols for g in gs):
        return None
    if any(sympy.simplify(e) != 0 for e in f - jac * x):
        return None
    players = ocp.game.players
    return LQGame.build(
        np.array(jac.evalf(), dtype=np.float64),
        [np.array(g.evalf(), dtype=np.float64) for g in gs],
        [p.q for p in players],
        [list(p.r) for p in players],
    )


NETWORK = NetworkFamily()
GAME = GameFamily()
