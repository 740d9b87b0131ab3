"""``pi.json`` (docs/pi-json.md): the document of a policy-iteration or learning run, written
and read here.

The writers build the document from a result - :func:`pi_summary` (policy iteration from the
model), :func:`learning_summary` (off-policy learning from a record),
:func:`evaluation_summary` (on-policy evaluation), :func:`identified_summary` (policy
iteration on agents identified from a record) and :func:`q_summary` (Q-learning from a
record) - with one agent block (:func:`agent_entry`) and, for a game, ``players`` in place of
``agents`` (:func:`as_players`); :func:`write_pi_json` writes it whole or not at all and
:func:`read_pi_json` reads it back, checked.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import sympy

from optcoord.errors import SpecError
from optcoord.io.documents import read_json
from optcoord.io.staged_output import staged_directory, write_json
from optcoord.optimal.bases import Basis
from optcoord.optimal.from_data.identified_pi import IdentifiedResult
from optcoord.optimal.from_data.off_policy import OffPolicyResult, OffPolicySettings
from optcoord.optimal.from_data.output_error import LinearFit
from optcoord.optimal.from_data.q_from_record import QRecordResult
from optcoord.optimal.from_data.record_evaluation import OnPolicyResult
from optcoord.optimal.model_based.policy_iteration import PIResult

__all__ = [
    "FILE",
    "agent_entry",
    "as_players",
    "evaluation_summary",
    "identified_summary",
    "learning_summary",
    "pi_summary",
    "q_summary",
    "read_pi_json",
    "write_pi_json",
]

FILE = "pi.json"
"""The document's name in a run directory."""

REQUIRED = ("status", "success", "message", "method", "initial_policy", "iterations", "history")
"""The keys every pi.json has, besides its ``agents`` (``players`` for a game)."""

BLOCK = ("variables", "basis", "theta")
"""The keys of every policy-iteration agent block (Q-learning's blocks have ``variables``,
``pairs`` and ``theta``)."""


def pi_summary(
    result: PIResult, *, method: str, origin: str, players: bool = False
) -> dict[str, Any]:
    """The pi.json contract; a game's lists ``players`` (each with ``player``) in place of
    ``agents``."""
    summary = _pi_document(result, method=method, origin=origin)
    return as_players(summary) if players else summary


def as_players(summary: dict[str, Any]) -> dict[str, Any]:
    """A pi.json of a ``[game]`` file: ``problem`` is ``"game"`` and ``players`` (each with
    ``player``) replaces ``agents`` (docs/pi-json.md)."""
    agents = summary.pop("agents")
    return {
        **summary,
        "problem": "game",
        "players": [
            {"player": a["agent"], **{k: v for k, v in a.items() if k != "agent"}} for a in agents
        ],
    }


def agent_entry(basis: Basis, theta: Any) -> dict[str, Any]:
    """One agent's block of ``pi.json`` (docs/pi-json.md): its basis (variables as
    ``[name, agent_index, state_index]``, functions as sympy-parsable strings) and its weights
    (None when it has none); the learning jobs add their own keys to it."""
    return {
        "agent": basis.agent,
        "basis_name": basis.name,
        "variables": [list(v) for v in basis.variables],
        "basis": basis.strings(),
        "theta": None if theta is None else np.asarray(theta).tolist(),
    }


def _pi_document(result: PIResult, *, method: str, origin: str) -> dict[str, Any]:
    return {
        "status": result.status,
        "success": result.success,
        "message": result.message,
        "method": method,
        "initial_policy": origin,
        "iterations": result.iterations,
        "monotone": result.monotone,
        "agents": [
            agent_entry(b, result.theta[i] if i < len(result.theta) else None)
            for i, b in enumerate(result.bases)
        ],
        "history": [
            {
                "iteration": k + 1,
                "change": rec.change,
                "agents": [
                    {
                        "theta": rec.theta[i],
                        "rank": rec.rank[i],
                        "condition": rec.condition[i],
                        "residual_norm": rec.residual_norm[i],
                        "relative_residual": rec.relative_residual[i],
                        "fixed_point_error": rec.fixed_point_error[i],
                        "probe_values": rec.probe_values[i],
                    }
                    for i in range(len(rec.theta))
                ],
            }
            for k, rec in enumerate(result.history)
        ],
    }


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


def _integrals(settings: OffPolicySettings, interval: int | None = None) -> dict[str, Any]:
    """How the integrals of a record were taken (``interval``: the one used, when the learner
    chose it)."""
    return {
        "quadrature": settings.quadrature,
        "samples_per_interval": interval or settings.interval,
        "tolerance": settings.evaluation_tolerance,
    }


def learning_summary(
    result: OffPolicyResult,
    *,
    record: str,
    origin: str,
    settings: OffPolicySettings,
) -> dict[str, Any]:
    """pi.json of a learned run (docs/pi-json.md, "from a record"); ``theta`` is null when no
    evaluation was solved (excitation lost at the first iteration)."""
    estimated = any(h.get("theta") is not None for h in result.history)
    return {
        **_header(result, "off-policy", record, origin),
        **_integrals(settings, result.interval),
        "error_estimate": result.error_estimate,
        "noise": dict(result.noise),
        "iterations": result.iterations,
        "agents": [
            agent_entry(b, result.theta[i] if estimated else None)
            | {
                "policy_features": [sympy.sstr(e) for e in result.features[i]],
                "policy_weights": result.policy_weights[i].tolist(),
            }
            for i, b in enumerate(result.bases)
        ],
        "history": list(result.history),
    }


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
        **_integrals(settings),
        "iterations": 1,
        "agents": [
            agent_entry(b, result.theta[i])
            | {"improved_policy": [sympy.sstr(e) for e in result.improved[i]]}
            for i, b in enumerate(bases)
        ],
        "history": [{"iteration": 1, "agents": list(result.diagnostics)}],
    }


def identified_summary(
    result: IdentifiedResult,
    bases: Sequence[Basis],
    *,
    record: str,
    origin: str,
    tolerance: float,
) -> dict[str, Any]:
    """pi.json of policy iteration on identified agents (docs/pi-json.md, "from a record"):
    each agent block adds its ``identified`` model (``a``, ``b``, the fit's status, the noise
    per state, the residuals' autocorrelation) and ``theta_sd``; ``theta`` is null when
    identification failed."""
    pi = result.pi
    history = _pi_document(pi, method="model", origin=origin)["history"] if pi else []
    return {
        **_header(result, "output-error", record, origin),
        "tolerance": tolerance,
        "error_estimate": result.error_estimate,
        "iterations": pi.iterations if pi else 0,
        "agents": [
            agent_entry(b, pi.theta[i] if pi and i < len(pi.theta) else None)
            | {
                "theta_sd": result.theta_sd[i].tolist() if result.theta_sd else None,
                "identified": _fit_entry(result.fits[i]) if i < len(result.fits) else None,
            }
            for i, b in enumerate(bases)
        ],
        "history": history,
    }


def _fit_entry(fit: LinearFit) -> dict[str, Any]:
    return {
        "status": fit.status,
        "message": fit.message,
        "a": fit.a.tolist(),
        "b": fit.b.tolist(),
        "noise": fit.noise.tolist(),
        "autocorrelation": fit.autocorrelation,
        "evaluations": fit.evaluations,
        "excitation": fit.excitation,
        "systematic": fit.systematic,
        "discretisation": fit.discretisation.tolist(),
    }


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


def write_pi_json(
    out_dir: str | Path, document: Mapping[str, Any], extra: Mapping[str, bytes] | None = None
) -> None:
    """Write ``pi.json`` (and the ``extra`` files, such as a convergence plot) into ``out_dir``,
    whole or not at all."""
    with staged_directory(out_dir) as stage:
        write_json(stage / FILE, document, null_non_finite=True)
        for name, content in (extra or {}).items():
            (stage / name).write_bytes(content)


def read_pi_json(path: str | Path) -> dict[str, Any]:
    """A ``pi.json`` (or the one in a run directory), checked: the keys every document has,
    ``agents`` or (``problem`` ``game``) ``players``, and each block's keys.

    Raises
    ------
    SpecError
        Naming the file and the key that is missing or of the wrong kind.
    """
    file = Path(path) / FILE if Path(path).is_dir() else Path(path)
    document = read_json(file)
    if not isinstance(document, dict):
        raise SpecError(str(file), "(top level)", "expected a JSON object")
    missing = [k for k in REQUIRED if k not in document]
    if missing:
        raise SpecError(str(file), missing[0], "missing (docs/pi-json.md)")
    blocks_key = "players" if document.get("problem") == "game" else "agents"
    blocks = document.get(blocks_key)
    if not isinstance(blocks, list):
        raise SpecError(str(file), blocks_key, "expected a list of blocks")
    needed = ("variables", "pairs", "theta") if document.get("algorithm") == "q-learning" else BLOCK
    for i, block in enumerate(blocks):
        absent = [k for k in needed if not isinstance(block, dict) or k not in block]
        if absent:
            raise SpecError(str(file), f"{blocks_key}[{i}].{absent[0]}", "missing")
    return document
