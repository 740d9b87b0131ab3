"""The ``[leader_signal]`` table of a problem file: a trajectory x_0(t), or dynamics
x_0' = f_0(x_0) with x_0(0) (docs/problem-files.md).

:class:`LeaderReader` is the part of the problem-file reader that reads it; every failure is a
:class:`~optcoord.errors.SpecError` naming the file and the key.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from optcoord.errors import DimensionError, ExpressionError
from optcoord.io.problem_values import ValueReader
from optcoord.model.agents import AgentModel
from optcoord.model.expressions import Expression, is_variable_name
from optcoord.model.leader import LeaderModel

__all__ = ["LeaderReader"]


class LeaderReader(ValueReader):
    """Reads ``[leader_signal]`` (a base of the problem-file reader)."""

    def leader_model(self, sig: Mapping[str, Any], agents: Sequence[AgentModel]) -> LeaderModel:
        """``[leader_signal]`` with ``f``: the leader's dynamics, its state names and x_0(0)."""
        if not agents:
            raise self.fail("leader_signal.f", "leader dynamics need the [[agents]] that follow")
        n = agents[0].n_states
        names = sig.get("state", list(agents[0].state))
        if (
            not isinstance(names, list)
            or len(names) != n
            or not all(is_variable_name(v) for v in names)
        ):
            raise self.fail("leader_signal.state", f"expected a list of {n} variable names")
        raw_f = sig["f"]
        if not isinstance(raw_f, list) or len(raw_f) != n:
            raise self.fail("leader_signal.f", f"expected a list of {n} expressions")
        f = [
            self.expression(e, f"leader_signal.f[{i}]", frozenset(names))
            for i, e in enumerate(raw_f)
        ]
        if "x0" not in sig:
            raise self.fail("leader_signal.x0", "missing: the leader's initial state x_0(0)")
        x0 = self.array(sig["x0"], "leader_signal.x0", [n])
        try:
            return LeaderModel.from_strings(names, [e.text for e in f], list(x0))
        except (ExpressionError, DimensionError) as exc:
            raise self.fail("leader_signal", str(exc)) from exc

    def leader_signal(self, sig: Mapping[str, Any], n_states: int | None) -> tuple[Expression, ...]:
        if "state" in sig:
            raise self.fail("leader_signal.state", "only with `f` (the leader's dynamics)")
        if "x0" not in sig:
            raise self.fail(
                "leader_signal.x0", "missing: the leader's trajectory, expressions in t"
            )
        raw = sig["x0"]
        if not isinstance(raw, list) or not raw or (n_states is not None and len(raw) != n_states):
            want = f"{n_states}" if n_states is not None else "n"
            raise self.fail("leader_signal.x0", f"expected a list of {want} expressions in t")
        return tuple(
            self.expression(t, f"leader_signal.x0[{i}]", frozenset({"t"}))
            for i, t in enumerate(raw)
        )
