"""The job behind ``optcoord pi FILE --data REC``: a record -> off-policy learning -> pi.json.

The learner (:mod:`optcoord.optimal.off_policy`) reads the record and, from the problem
file, only the network, the costs, the static leader and the initial policy; the agents'
f and g are used for nothing but the sizes (and, when the file gives no ``policy``, to pick
the default admissible one, as ``optcoord pi`` does).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import sympy

from optcoord import limits
from optcoord.errors import SpecError
from optcoord.io.records import read_record
from optcoord.io.staged_output import staged_directory, write_json
from optcoord.jobs.game import learn_game_from_record
from optcoord.jobs.pi import agent_entry, as_players, initial_policies, value_bases
from optcoord.model.game import GameProblem
from optcoord.model.problem import MultiagentProblem
from optcoord.model.records import Record
from optcoord.optimal.bases import BASES, Basis
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.off_policy import (
    OffPolicyResult,
    OffPolicySettings,
    numeric_policy,
    off_policy_iteration,
)
from optcoord.optimal.q_from_record import QRecordResult, q_iteration_from_record
from optcoord.optimal.record_evaluation import OnPolicyResult, evaluate_on_policy

__all__ = [
    "learn",
    "learn_from_record",
    "learning_settings",
    "learning_summary",
    "write_learning",
]


def learn_from_record(
    problem: MultiagentProblem | GameProblem,
    record_path: str | Path,
    *,
    basis: str = "quadratic",
    settings: OffPolicySettings | None = None,
) -> tuple[OffPolicyResult, str]:
    """Off-policy learning on a problem file's network and costs from a record file.

    Returns the result and where the initial target policy came from.

    Raises
    ------
    SpecError
        For a record that cannot be read or does not fit the problem (docs/records.md), or
        a problem without an admissible initial policy.
    """
    s = settings or OffPolicySettings()
    if isinstance(problem, GameProblem):
        return learn_game_from_record(problem, record_path, basis=basis, settings=s)
    ocp, record, bases, policies, origin = _prepare(problem, record_path, basis)
    initial = [numeric_policy(f) for f in policies]
    extra = [_in_basis_symbols(problem, i) for i in range(ocp.n_agents)]
    result = off_policy_iteration(record, ocp, bases, initial, s, multipliers=extra)
    return result, origin


def _prepare(
    problem: MultiagentProblem, record_path: str | Path, basis: str
) -> tuple[NetworkOCP, Record, list[Basis], list[ca.Function], str]:
    """What both learners check and build from the file and the record before any work: the
    basis name, the size limit, the OCP, the record (its leader static like the problem's),
    the bases and the initial policies."""
    if basis not in BASES:
        raise SpecError(problem.source, "--basis", f"expected one of {', '.join(BASES)}")
    limits.require("dense_agents", problem.n_agents, "agents for policy iteration")
    ocp = NetworkOCP.from_problem(problem)
    record = read_record(record_path)
    if ocp.pinning.any() and record.leader is not None and not ocp.moving:
        moved = np.abs(record.leader - ocp.leader).max()
        if moved > 1e-9 * (1.0 + float(np.abs(ocp.leader).max())):
            raise SpecError(
                record.source,
                "x0",
                f"the problem's leader is static at {ocp.leader.tolist()}; the record's moves "
                f"(by up to {moved:.3g})",
            )
    if ocp.policy_functions(problem) is None and not all(a.known for a in problem.agents):
        raise SpecError(
            problem.source,
            "agents.policy",
            "give every agent an admissible `policy`: without f and g none can be chosen",
        )
    policies, origin = initial_policies(problem, ocp)
    if policies is None:
        raise SpecError(problem.source, "agents.policy", f"no admissible policy: {origin}")
    return ocp, record, list(value_bases(ocp, basis)), policies, origin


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


def _header(result: Any, algorithm: str, record: str, origin: str) -> dict[str, Any]:
    """The keys every pi.json of a record starts with (docs/pi-json.md)."""
    return {
        "status": result.status,
        "success": result.success,
        "message": result.message,
        "method": "data",
        "algorithm": algorithm,
        "record": record,
        "initial_policy": origin,
    }


def learning_summary(
    result: OffPolicyResult,
    *,
    record: str,
    origin: str,
    settings: OffPolicySettings,
) -> dict[str, Any]:
    """pi.json of a learned run (docs/pi-json.md, "from a record")."""
    return {
        **_header(result, "off-policy", record, origin),
        "quadrature": settings.quadrature,
        "samples_per_interval": settings.samples_per_interval,
        "iterations": result.iterations,
        "agents": [
            agent_entry(b, result.theta[i])
            | {
                "policy_features": [sympy.sstr(e) for e in result.features[i]],
                "policy_weights": result.policy_weights[i].tolist(),
            }
            for i, b in enumerate(result.bases)
        ],
        "history": list(result.history),
    }


def write_learning(out_dir: str | Path, summary: dict[str, Any]) -> None:
    """Write pi.json, whole or not at all."""
    with staged_directory(out_dir) as stage:
        write_json(stage / "pi.json", summary)


def learning_settings(
    problem: MultiagentProblem | GameProblem, *, rule: str, per: int, algorithm: str
) -> OffPolicySettings:
    """The learning settings of ``pi --data``, checked before any work."""
    try:
        settings = OffPolicySettings(samples_per_interval=per, quadrature=rule)
    except ValueError as exc:
        raise SpecError("command line", "--interval", str(exc)) from exc
    if isinstance(problem, GameProblem) and algorithm != "off-policy":
        raise SpecError("command line", "--algorithm", "a game learns off-policy only")
    return settings


def learn(
    problem: MultiagentProblem | GameProblem,
    record_path: str,
    *,
    basis: str,
    settings: OffPolicySettings,
    algorithm: str = "off-policy",
    gamma: float = 0.98,
) -> tuple[OffPolicyResult | OnPolicyResult | QRecordResult, str, dict[str, Any]]:
    """``optcoord pi FILE --data REC [--algorithm]``: the result, where its initial policy came
    from, and the pi.json document."""
    if isinstance(problem, GameProblem):
        learned, origin = learn_game_from_record(
            problem, record_path, basis=basis, settings=settings
        )
        summary = learning_summary(learned, record=record_path, origin=origin, settings=settings)
        return learned, origin, as_players(summary)
    if algorithm == "q-learning":
        q_result, origin = q_learn_record(problem, record_path, gamma=gamma)
        return q_result, origin, q_summary(q_result, record=record_path, origin=origin, gamma=gamma)
    if algorithm == "on-policy":
        result, origin, bases = evaluate_record(
            problem, record_path, basis=basis, settings=settings
        )
        summary = evaluation_summary(
            result, bases, record=record_path, origin=origin, settings=settings
        )
        return result, origin, summary
    learned, origin = learn_from_record(problem, record_path, basis=basis, settings=settings)
    summary = learning_summary(learned, record=record_path, origin=origin, settings=settings)
    return learned, origin, summary


def evaluate_record(
    problem: MultiagentProblem,
    record_path: str | Path,
    *,
    basis: str,
    settings: OffPolicySettings,
) -> tuple[OnPolicyResult, str, list[Basis]]:
    """On-policy evaluation (Algorithm 1's step) of the policy that made the record; g from
    the problem file (f is not read)."""
    problem.require_models("on-policy evaluation (the improvement (39) needs g)")
    ocp, record, bases, policies, origin = _prepare(problem, record_path, basis)
    numeric = [numeric_policy(f) for f in policies]
    return evaluate_on_policy(record, ocp, bases, numeric, settings), origin, bases


def evaluation_summary(
    result: OnPolicyResult,
    bases: Sequence[Basis],
    *,
    record: str,
    origin: str,
    settings: OffPolicySettings,
) -> dict[str, Any]:
    """pi.json of an on-policy evaluation (docs/pi-json.md, "from a record")."""
    return {
        **_header(result, "on-policy", record, origin),
        "quadrature": settings.quadrature,
        "samples_per_interval": settings.samples_per_interval,
        "iterations": 1,
        "agents": [
            agent_entry(b, result.theta[i])
            | {"improved_policy": [sympy.sstr(e) for e in result.improved[i]]}
            for i, b in enumerate(bases)
        ],
        "history": [{"iteration": 1, "agents": list(result.diagnostics)}],
    }


def q_learn_record(
    problem: MultiagentProblem, record_path: str | Path, *, gamma: float
) -> tuple[QRecordResult, str]:
    """Batch Q-policy iteration on a record of discrete-time steps, from the file's linear
    initial policy ``u = -K X`` (its Jacobian, checked linear)."""
    if not 0 < gamma <= 1:
        raise SpecError("command line", "--gamma", f"expected a number in (0, 1], got {gamma}")
    limits.require("dense_agents", problem.n_agents, "agents for Q-learning")
    ocp = NetworkOCP.from_problem(problem)
    policies = ocp.policy_functions(problem)
    if policies is None:
        raise SpecError(
            problem.source, "agents.policy", "Q-learning needs every agent's linear `policy`"
        )
    width = ocp.n_agents * ocp.n_states
    x = ca.SX.sym("X", width)
    joint = ca.Function("u", [x], [ca.vertcat(*[p(x) for p in policies])])
    gain = -np.asarray(ca.Function("k", [x], [ca.jacobian(joint(x), x)])(np.zeros(width)))
    probe = np.random.default_rng(0).normal(size=(width, 5))
    if np.abs(np.asarray(joint.map(5)(probe)) + gain @ probe).max() > 1e-9:
        raise SpecError(
            problem.source, "agents.policy", "Q-learning from a record needs linear policies"
        )
    record = read_record(record_path)
    return q_iteration_from_record(record, ocp, gain, gamma=gamma), "the problem file's `policy`"


def q_summary(result: QRecordResult, *, record: str, origin: str, gamma: float) -> dict[str, Any]:
    """pi.json of Q-learning from a record (docs/pi-json.md, "from a record")."""
    return {
        **_header(result, "q-learning", record, origin),
        "gamma": gamma,
        "iterations": result.iterations,
        "gain": result.gain.tolist(),
        "agents": [
            {
                "agent": i,
                "variables": list(result.variables[i]),
                "pairs": [list(p) for p in result.pairs[i]],
                "theta": result.theta[i].tolist(),
            }
            for i in range(len(result.theta))
        ],
        "history": [{"iteration": k + 1, "change": c} for k, c in enumerate(result.history)],
    }
