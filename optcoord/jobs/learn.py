"""The job behind ``optcoord pi FILE --data REC``: a record -> off-policy learning -> pi.json.

The learner (:mod:`optcoord.optimal.from_data.off_policy`) reads the record and, from the problem
file, only the network, the costs, the static leader and the initial policy; the agents'
f and g are used for nothing but the sizes (and, when the file gives no ``policy``, to pick
the default admissible one, as ``optcoord pi`` does).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any, cast

import casadi as ca
import numpy as np

from optcoord import limits
from optcoord.errors import DimensionError, SpecError
from optcoord.io.pi_json import (
    as_players,
    evaluation_summary,
    identified_summary,
    learning_summary,
    q_summary,
)
from optcoord.io.records import RecordFile, read_record
from optcoord.jobs.families import NETWORK, ProblemFile, family
from optcoord.model.problem import MultiagentProblem
from optcoord.optimal.bases import Basis
from optcoord.optimal.from_data.identified_pi import IdentifiedResult, identified_policy_iteration
from optcoord.optimal.from_data.off_policy import (
    OffPolicyResult,
    OffPolicySettings,
    numeric_policy,
    off_policy_iteration,
)
from optcoord.optimal.from_data.q_from_record import QRecordResult, q_iteration_from_record
from optcoord.optimal.from_data.record_evaluation import OnPolicyResult, evaluate_on_policy
from optcoord.optimal.network_ocp import NetworkOCP

__all__ = [
    "identify_and_iterate",
    "learn",
    "learn_from_record",
    "learning_settings",
    "record_settings",
]

OUTPUT_ERROR_HINT = (
    "; for agents known to be linear, --algorithm output-error identifies them from whole "
    "episodes, which is several times more accurate under noise (docs/policy-iteration.md)"
)
"""Appended to an off-policy run's message when noise left its value inaccurate."""


def learn_from_record(
    problem: ProblemFile,
    record_path: str | Path | RecordFile,
    *,
    basis: str = "quadratic",
    settings: OffPolicySettings | None = None,
    on_interval: Callable[[int, float], None] | None = None,
    information: str = "neighbours",
) -> tuple[OffPolicyResult, str]:
    """Off-policy learning of every agent's (player's) value and policy from a record file:
    only the network (or the shared state), the costs, the static leader and the initial
    policy are read from the problem, with the ``multipliers`` as extra regressors;
    ``on_interval`` follows the intervals a noisy record is tried on; ``information`` ``full``
    puts every agent's basis over every agent's state (``--information``).

    Returns the result and where the initial target policy came from.

    Raises
    ------
    SpecError
        For a record that cannot be read or does not fit the problem (docs/records.md), or
        a problem without an admissible initial policy.
    """
    setup = family(problem).learning_setup(problem, record_path, basis, information)
    initial = [numeric_policy(f) for f in setup.policies]
    try:
        result = off_policy_iteration(
            setup.record,
            setup.ocp,
            setup.bases,
            initial,
            settings or OffPolicySettings(),
            multipliers=setup.multipliers,
            on_interval=on_interval,
        )
    except DimensionError as exc:
        raise SpecError(setup.record.source, "u", str(exc)) from exc
    return result, setup.origin


def record_settings(options: Mapping[str, Any]) -> OffPolicySettings:
    """The settings of learning from a record from a job's options ``quadrature``,
    ``interval``, ``tolerance`` and ``state_noise`` (absent or None: the defaults of
    :class:`~optcoord.optimal.from_data.off_policy.OffPolicySettings`),
    checked before any work.

    Raises
    ------
    SpecError
        Naming the flag and what was expected.
    """
    given = {
        field: options[key]
        for key, field in (
            ("quadrature", "quadrature"),
            ("interval", "samples_per_interval"),
            ("tolerance", "evaluation_tolerance"),
            ("state_noise", "state_noise"),
        )
        if options.get(key) is not None
    }
    try:
        return OffPolicySettings(**given)
    except ValueError as exc:
        flags = {
            "evaluation": "--tolerance",
            "state_noise": "--state-noise",
            "quadrature": "--quadrature",
        }
        flag = next((f for k, f in flags.items() if str(exc).startswith(k)), "--interval")
        raise SpecError("command line", flag, str(exc)) from exc


def learning_settings(problem: ProblemFile, options: Mapping[str, Any]) -> OffPolicySettings:
    """The learning settings of ``pi --data`` (:func:`record_settings`) and its
    ``algorithm``, checked before any work."""
    settings = record_settings(options)
    algorithm = options.get("algorithm", "off-policy")
    kind = family(problem)
    if algorithm not in kind.algorithms:
        raise SpecError(
            "command line",
            "--algorithm",
            f"a {kind.noun} learns {' or '.join(kind.algorithms)} only, not {algorithm}",
        )
    return settings


def learn(
    problem: ProblemFile,
    record_path: str,
    *,
    mapping: str | None = None,
    basis: str,
    settings: OffPolicySettings,
    algorithm: str = "off-policy",
    gamma: float = 0.98,
    on_interval: Callable[[int, float], None] | None = None,
    information: str = "neighbours",
) -> tuple[
    OffPolicyResult | OnPolicyResult | QRecordResult | IdentifiedResult, str, dict[str, Any]
]:
    """``optcoord pi FILE --data REC [--algorithm]``: the result, where its initial policy came
    from, and the pi.json document (``algorithm`` as :func:`learning_settings` admitted it for
    the problem's family: on-policy, output-error and q-learning for a network only); a robot
    log is read through its ``mapping`` file."""
    source = RecordFile(record_path, mapping)
    if algorithm == "output-error":
        network = cast(MultiagentProblem, problem)
        found, origin, bases = identify_and_iterate(
            network,
            source,
            basis=basis,
            settings=settings,
            information=information,
            on_fit=on_interval,
        )
        tolerance = settings.evaluation_tolerance
        summary = identified_summary(
            found, bases, record=record_path, origin=origin, tolerance=tolerance
        )
        return found, origin, summary
    if algorithm == "q-learning":
        network = cast(MultiagentProblem, problem)
        q_result, origin = q_learn_record(network, source, gamma=gamma)
        return q_result, origin, q_summary(q_result, record=record_path, origin=origin, gamma=gamma)
    if algorithm == "on-policy":
        result, origin, bases = evaluate_record(
            cast(MultiagentProblem, problem),
            source,
            basis=basis,
            settings=settings,
            information=information,
        )
        summary = evaluation_summary(
            result, bases, record=record_path, origin=origin, settings=settings
        )
        return result, origin, summary
    learned, origin = learn_from_record(
        problem,
        source,
        basis=basis,
        settings=settings,
        on_interval=on_interval,
        information=information,
    )
    players = family(problem).players
    if learned.status == "evaluation_inaccurate" and learned.noise.get("noisy") and not players:
        learned = replace(learned, message=learned.message + OUTPUT_ERROR_HINT)
    summary = learning_summary(learned, record=record_path, origin=origin, settings=settings)
    return learned, origin, as_players(summary) if players else summary


def evaluate_record(
    problem: MultiagentProblem,
    record_path: str | Path | RecordFile,
    *,
    basis: str,
    settings: OffPolicySettings,
    information: str = "neighbours",
) -> tuple[OnPolicyResult, str, list[Basis]]:
    """On-policy evaluation (Algorithm 1's step) of the policy that made the record; g from
    the problem file (f is not read)."""
    problem.require_models("on-policy evaluation (the improvement (39) needs g)")
    setup = NETWORK.learning_setup(problem, record_path, basis, information)
    numeric = [numeric_policy(f) for f in setup.policies]
    ocp = cast(NetworkOCP, setup.ocp)
    result = evaluate_on_policy(setup.record, ocp, setup.bases, numeric, settings)
    return result, setup.origin, setup.bases


def identify_and_iterate(
    problem: MultiagentProblem,
    record_path: str | Path | RecordFile,
    *,
    basis: str,
    settings: OffPolicySettings,
    information: str = "neighbours",
    on_fit: Callable[[int, int], None] | None = None,
) -> tuple[IdentifiedResult, str, list[Basis]]:
    """Policy iteration on the agents identified from the record (``--algorithm
    output-error``, :mod:`optcoord.optimal.from_data.identified_pi`): the problem file's agents
    give only the sizes and, when they are all one model, that one model is identified from
    every agent's samples; ``settings.evaluation_tolerance`` bounds the error estimate of a
    ``converged`` result (``--tolerance``)."""
    setup = NETWORK.learning_setup(problem, record_path, basis, information)
    ocp = cast(NetworkOCP, setup.ocp)
    result = identified_policy_iteration(
        setup.record,
        ocp,
        setup.bases,
        list(setup.policies),
        tolerance=settings.evaluation_tolerance,
        identical=all(a == problem.agents[0] for a in problem.agents),
        on_fit=on_fit,
    )
    return result, setup.origin, setup.bases


def q_learn_record(
    problem: MultiagentProblem, record_path: str | Path | RecordFile, *, gamma: float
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
