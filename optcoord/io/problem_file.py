"""Problem files (TOML or JSON) -> :class:`~optcoord.model.problem.MultiagentProblem`.

The schema is documented key by key in ``docs/problem-files.md``.  Every rule is checked here
with the key path in the message (``network.matrices[1][2][2]``), so that the command line can
print one line naming the file, the key and what was expected.  Unknown keys are errors.
Expression strings go through :mod:`optcoord.model.expressions`; nothing in a file is executed.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from optcoord.errors import DimensionError, ExpressionError, OptcoordError
from optcoord.io.documents import read_document
from optcoord.io.problem_costs import CostReader
from optcoord.io.problem_game import game_from_dict, is_game
from optcoord.io.problem_leader import LeaderReader
from optcoord.io.problem_values import kind
from optcoord.model.agents import PRESETS, AgentModel, preset
from optcoord.model.expressions import Expression
from optcoord.model.game import GameProblem
from optcoord.model.network import SwitchingSequence, Topology
from optcoord.model.problem import MultiagentProblem

__all__ = ["SCHEMA", "SMALLEST_TIME", "load_any", "load_problem", "problem_from_dict"]

SMALLEST_TIME = float(np.finfo(float).tiny)
"""The shortest dwell time or positive delay accepted, in seconds (2.2e-308, the smallest normal
float): a subnormal time has lost its precision, and the gain bounds divide by it."""

SCHEMA: dict[str, frozenset[str]] = {
    "": frozenset({"network", "leader_signal", "agents", "cost", "gains"}),
    "network": frozenset(
        {
            "matrices",
            "edges",
            "agents",
            "dwell",
            "periodic",
            "delay",
            "leader",
            "dwell_lower",
            "dwell_upper",
            "t0",
            "window",
        }
    ),
    "leader_signal": frozenset({"x0", "f", "state"}),
    "agents": frozenset(
        {
            "preset",
            "params",
            "state",
            "input",
            "f",
            "g",
            "model",
            "initial",
            "policy",
            "multipliers",
            "count",
        }
    ),
    "cost": frozenset({"Q", "R", "form", "R_neighbours"}),
    "gains": frozenset(
        {
            "theorem",
            "objective",
            "horizon",
            "margin",
            "equal_gain",
            "u_max",
            "link_cap",
            "link_lower",
            "link_weights",
            "method",
        }
    ),
}
"""The keys allowed in each table of a problem file."""

FloatArray = NDArray[np.float64]

_INDEX = re.compile(r"[0-9]{1,9}")
"""An agent index in a link key "i,j": ASCII digits only (``str.isdigit`` accepts ``²``)."""


def load_problem(path: str | Path) -> MultiagentProblem:
    """Read a TOML (``.toml``) or JSON (``.json``) problem file.

    The file's size is checked before it is read (:func:`~optcoord.io.documents.read_document`).

    Raises
    ------
    SpecError
        For anything that makes the file unusable; the message names the file and the key.
    """
    return problem_from_dict(read_document(path), source=str(path))


def load_any(path: str | Path) -> MultiagentProblem | GameProblem:
    """A problem file, or a ``[game]`` file (:mod:`optcoord.io.problem_game`): what
    ``optcoord pi``, ``optimality`` and ``record`` read."""
    data = read_document(path)
    if is_game(data):
        return game_from_dict(data, source=str(path))
    return problem_from_dict(data, source=str(path))


def problem_from_dict(data: Any, *, source: str = "<dict>") -> MultiagentProblem:
    """Build a problem from the parsed contents of a problem file (see :func:`load_problem`)."""
    return ProblemReader(source).problem(data)


class ProblemReader(CostReader, LeaderReader):
    """Validates one file's contents, raising SpecError with the key path (``schema``: the
    keys allowed per table, :data:`SCHEMA` for a network problem file)."""

    def __init__(self, source: str, schema: Mapping[str, frozenset[str]] = SCHEMA) -> None:
        super().__init__(source, schema)

    # -- the file ---------------------------------------------------------------------------
    def problem(self, data: Any) -> MultiagentProblem:
        if is_game(data):
            raise self.fail(
                "game",
                "a shared-state game has no network: `optcoord pi`, `optimality` and "
                "`record` read it, this command does not",
            )
        for name in ("formation", "coverage"):
            if isinstance(data, Mapping) and name in data:
                raise self.fail(name, f"a [{name}] file: run it with `optcoord {name}`")
        top = self.table(data, "", "")
        if "network" not in top:
            raise self.fail("network", "missing: every problem file needs a [network] table")
        network, window, pinning_gains = self.network(top["network"])
        n_agents = network.n_agents
        agents: tuple[AgentModel, ...] = ()
        initial: FloatArray | None = None
        policies: tuple[tuple[Expression, ...] | None, ...] = ()
        multipliers: tuple[tuple[Expression, ...], ...] = ()
        if "agents" in top:
            agents, initial, policies, multipliers = self.agents(top["agents"], n_agents)
        leader_signal, leader_model = None, None
        if "leader_signal" in top:
            n_states = agents[0].n_states if agents else None
            sig = self.table(top["leader_signal"], "leader_signal", "leader_signal")
            if "f" in sig:
                leader_model = self.leader_model(sig, agents)
            else:
                leader_signal = self.leader_signal(sig, n_states)
        gains: dict[str, Any] = {}
        if "gains" in top:
            gains = self.gains(top["gains"], n_agents)
        cost = None
        if "cost" in top:
            if not agents:
                raise self.fail("cost", "a [cost] table needs the [[agents]] it weighs")
            cost = self.cost(top["cost"], network, agents)
        return MultiagentProblem(
            network=network,
            agents=agents,
            initial=initial,
            policies=policies,
            multipliers=multipliers,
            cost=cost,
            pinning=pinning_gains,
            leader_signal=leader_signal,
            leader_model=leader_model,
            window=window,
            gains=gains,
            source=self.source,
        )

    def network(self, value: Any) -> tuple[SwitchingSequence, int | None, FloatArray | None]:
        # Long on purpose: the [network] keys depend on each other (matrices or edges, agents,
        # dwell per matrix, delay shape); one pass keeps every error naming its key.
        net = self.table(value, "network", "network")
        if ("matrices" in net) == ("edges" in net):
            raise self.fail("network.matrices", "give exactly one of `matrices` or `edges`")
        if "matrices" in net:
            if "agents" in net:
                raise self.fail("network.agents", "only used with `edges` (matrices give N)")
            tops = self.matrices(net["matrices"])
        else:
            if "agents" not in net:
                raise self.fail("network.agents", "missing: `edges` needs the number of agents")
            n_agents = self.integer(net["agents"], "network.agents", minimum=1)
            self.within("agents", n_agents, "network.agents", "agents")
            tops = self.edge_lists(net["edges"], n_agents)
        n, k = tops[0].n_agents, len(tops)
        dwell: Any = 1.0
        if "dwell" in net:
            raw = net["dwell"]
            dwell = (
                self.array(raw, "network.dwell", [k])
                if isinstance(raw, list)
                else self.number(raw, "network.dwell")
            )
            for i, d in enumerate(np.atleast_1d(dwell)):
                at = f"network.dwell[{i}]" if isinstance(raw, list) else "network.dwell"
                if not d >= SMALLEST_TIME:
                    raise self.fail(
                        at,
                        f"dwell times must be > 0 seconds (at least {SMALLEST_TIME:.3g}), "
                        f"got {d:g}",
                    )
                self.within("horizon", float(d), at, "dwell time (seconds)")
        delay: Any = 0.0
        if "delay" in net:
            raw = net["delay"]
            delay = (
                self.array(raw, "network.delay", [n, n])
                if isinstance(raw, list)
                else self.number(raw, "network.delay")
            )
            lags = np.atleast_2d(delay)
            bad = np.argwhere((lags < 0) | ((lags > 0) & (lags < SMALLEST_TIME)))
            if bad.size:
                at = "network.delay" + (
                    "".join(f"[{i}]" for i in bad[0]) if isinstance(raw, list) else ""
                )
                raise self.fail(
                    at, f"delays must be >= 0 seconds (0, or at least {SMALLEST_TIME:.3g})"
                )
        bounds = {
            b: self.number(net[b], f"network.{b}", minimum=SMALLEST_TIME)
            for b in ("dwell_lower", "dwell_upper")
            if b in net
        }
        t0 = self.number(net.get("t0", 0.0), "network.t0", minimum=0.0)
        self.within("horizon", t0, "network.t0", "first switching instant (seconds)")
        periodic = self.boolean(net.get("periodic", False), "network.periodic")
        window = None
        if "window" in net:
            window = self.integer(net["window"], "network.window", minimum=1)
            if not periodic and window > k:
                raise self.fail(
                    "network.window",
                    f"a window of {window} is longer than the {k} matrices of a finite sequence",
                )
        gains = None
        if "leader" in net:
            gains = self.array(net["leader"], "network.leader", [n])
            if np.any(gains < 0):
                i = int(np.flatnonzero(gains < 0)[0])
                raise self.fail(f"network.leader[{i}]", "pinning gains b_i0 must be >= 0")
        try:
            seq = SwitchingSequence(tops, dwell, periodic=periodic, delay=delay, t0=t0, **bounds)
        except OptcoordError as exc:
            key, _, text = str(exc).partition(": ")
            raise self.fail(f"network.{key}", text) from exc
        return seq, window, gains

    def matrices(self, value: Any) -> list[Topology]:
        key = "network.matrices"
        if not isinstance(value, list) or not value:
            raise self.fail(key, f"expected a non-empty list of N x N matrices, got {kind(value)}")
        self.within("matrices", len(value), key, "matrices")
        first = value[0]
        n = len(first) if isinstance(first, list) else 0
        if n == 0:
            raise self.fail(f"{key}[0]", "expected an N x N matrix (a list of N rows)")
        self.within("agents", n, f"{key}[0]", "agents (rows)")
        tops = []
        for k, m in enumerate(value):
            self.square(m, f"{key}[{k}]", n, first=k == 0)
            arr = self.array(m, f"{key}[{k}]", [n, n])
            bad = np.argwhere((arr != 0) & (arr != 1))
            if bad.size:
                i, j = bad[0]
                raise self.fail(f"{key}[{k}][{i}][{j}]", f"expected 0 or 1, got {arr[i, j]:g}")
            missing = np.flatnonzero(np.diag(arr) != 1)
            if missing.size:
                i = int(missing[0])
                raise self.fail(
                    f"{key}[{k}][{i}][{i}]",
                    "expected 1: s_ii = 1 (every agent knows its own state)",
                )
            tops.append(Topology(arr))
        return tops

    def edge_lists(self, value: Any, n: int) -> list[Topology]:
        key = "network.edges"
        if not isinstance(value, list) or not value:
            raise self.fail(key, "expected a non-empty list (one list of [i, j] pairs per matrix)")
        self.within("matrices", len(value), key, "matrices")
        tops = []
        for k, pairs in enumerate(value):
            if not isinstance(pairs, list):
                raise self.fail(
                    f"{key}[{k}]", f"expected a list of [i, j] pairs, got {kind(pairs)}"
                )
            for e, pair in enumerate(pairs):
                ok = (
                    isinstance(pair, list)
                    and len(pair) == 2
                    and all(
                        isinstance(v, int) and not isinstance(v, bool) and 0 <= v < n for v in pair
                    )
                )
                if not ok:
                    raise self.fail(
                        f"{key}[{k}][{e}]",
                        f"expected a pair [i, j] of agent indices in 0..{n - 1}, got {pair!r}",
                    )
            tops.append(Topology.from_edges(n, np.asarray(pairs, dtype=np.intp).reshape(-1, 2)))
        return tops

    def agents(
        self, value: Any, n_agents: int
    ) -> tuple[tuple[AgentModel, ...], FloatArray | None, tuple[Any, ...], tuple[Any, ...]]:
        tables = [value] if isinstance(value, Mapping) else value
        if not isinstance(tables, list) or not tables:
            raise self.fail("agents", "expected one [[agents]] table per agent (or with count)")
        models: list[AgentModel] = []
        initial: list[FloatArray | None] = []
        policies: list[tuple[Expression, ...] | None] = []
        multipliers: list[tuple[Expression, ...]] = []
        for a, raw in enumerate(tables):
            key = f"agents[{a}]"
            entry = self.table(raw, key, "agents")
            count = self.integer(entry.get("count", 1), f"{key}.count", minimum=1)
            if len(models) + count > n_agents:  # checked before any per-agent list is built
                raise self.fail(
                    f"{key}.count",
                    f"{len(models) + count} agents so far, more than the {n_agents} of the network",
                )
            model = self.agent_model(entry, key)
            models += [model] * count
            initial += self.initial(entry, key, model.n_states, count)
            policy = (
                self.policy(entry["policy"], f"{key}.policy", model, n_agents)
                if "policy" in entry
                else None
            )
            policies += [policy] * count
            extra = entry.get("multipliers", [])
            if not isinstance(extra, list):
                raise self.fail(
                    f"{key}.multipliers", f"expected a list of strings, got {kind(extra)}"
                )
            texts = self.strings(extra, f"{key}.multipliers", len(extra))
            multipliers += [
                tuple(
                    self.policy_expression(t, f"{key}.multipliers[{k}]", model, n_agents)
                    for k, t in enumerate(texts)
                )
            ] * count
        if len(models) != n_agents:
            raise self.fail(
                "agents",
                f"expected {n_agents} agents to match the {n_agents} x "
                f"{n_agents} network, got {len(models)}",
            )
        dims = {m.n_states for m in models}
        if len(dims) > 1:
            raise self.fail(
                "agents", f"every agent needs the same state dimension, got {sorted(dims)}"
            )
        given = [x for x in initial if x is not None]
        if given and len(given) != len(initial):
            i = next(i for i, x in enumerate(initial) if x is None)
            raise self.fail(
                "agents", f"give `initial` for every agent or for none (agent {i} has none)"
            )
        states = np.vstack(given) if given else None
        return tuple(models), states, tuple(policies), tuple(multipliers)

    def agent_model(self, entry: Mapping[str, Any], key: str) -> AgentModel:
        custom = [k for k in ("state", "input", "f", "g", "model") if k in entry]
        params: dict[str, float] = {}
        if "params" in entry:
            raw = entry["params"]
            if not isinstance(raw, Mapping):
                raise self.fail(f"{key}.params", f"expected a table of numbers, got {kind(raw)}")
            params = {str(k): self.number(v, f"{key}.params.{k}") for k, v in raw.items()}
        try:
            if "preset" in entry:
                if custom:
                    raise self.fail(f"{key}.{custom[0]}", "give either `preset` or the model keys")
                name = entry["preset"]
                if not isinstance(name, str) or name not in PRESETS:
                    raise self.fail(
                        f"{key}.preset", f"expected one of {', '.join(PRESETS)}, got {name!r}"
                    )
                return preset(name, params=params)
            if "model" in entry:
                return self.unknown_agent(entry, key, params)
            missing = [k for k in ("state", "input", "f", "g") if k not in entry]
            if missing:
                raise self.fail(
                    f"{key}.{missing[0]}", "missing: give `preset`, or all of state, input, f and g"
                )
            state = self.names(entry["state"], f"{key}.state")
            inputs = self.names(entry["input"], f"{key}.input")
            f = self.strings(entry["f"], f"{key}.f", len(state))
            g_raw = entry["g"]
            if not isinstance(g_raw, list) or len(g_raw) != len(state):
                raise self.fail(
                    f"{key}.g", f"expected {len(state)} rows of {len(inputs)} expressions"
                )
            g = [self.strings(row, f"{key}.g[{i}]", len(inputs)) for i, row in enumerate(g_raw)]
            return AgentModel.from_strings(state, inputs, f, g, params=params)
        except (ExpressionError, DimensionError) as exc:
            sub, _, text = str(exc).partition(": ")
            raise self.fail(f"{key}.{sub}", text) from exc

    def unknown_agent(
        self, entry: Mapping[str, Any], key: str, params: dict[str, float]
    ) -> AgentModel:
        """``model = "unknown"``: state and input names, no f and g (learning from records)."""
        if entry["model"] != "unknown":
            raise self.fail(f"{key}.model", f'expected "unknown", got {entry["model"]!r}')
        given = [k for k in ("f", "g") if k in entry]
        if given:
            raise self.fail(f"{key}.{given[0]}", 'a model = "unknown" agent has no f and g')
        missing = [k for k in ("state", "input") if k not in entry]
        if missing:
            raise self.fail(
                f"{key}.{missing[0]}", 'missing: model = "unknown" needs state and input'
            )
        state = self.names(entry["state"], f"{key}.state")
        inputs = self.names(entry["input"], f"{key}.input")
        return AgentModel.unknown(state, inputs, params=params)

    def initial(
        self, entry: Mapping[str, Any], key: str, n: int, count: int
    ) -> list[FloatArray | None]:
        if "initial" not in entry:
            return [None] * count
        raw = entry["initial"]
        if count > 1 and isinstance(raw, list) and raw and isinstance(raw[0], list):
            arr = self.array(raw, f"{key}.initial", [count, n])
            return list(arr)
        return [self.array(raw, f"{key}.initial", [n])] * count

    def policy(
        self, value: Any, key: str, model: AgentModel, n_agents: int
    ) -> tuple[Expression, ...]:
        texts = self.strings(value, key, model.n_inputs)
        return tuple(
            self.policy_expression(t, f"{key}[{i}]", model, n_agents) for i, t in enumerate(texts)
        )

    def policy_expression(
        self, text: str, key: str, model: AgentModel, n_agents: int
    ) -> Expression:
        """An expression in the agent's own state names and params; ``name[j]`` is agent j's."""
        allowed = frozenset(model.state) | frozenset(model.params)
        return self.expression(
            text, key, allowed, indexable=frozenset(model.state), max_index=n_agents
        )

    def gains(self, value: Any, n: int) -> dict[str, Any]:
        """The [gains] table: settings of the sign-consensus gain synthesis (report Sec. 4.2)."""
        from optcoord.consensus.names import GAIN_METHODS as METHODS
        from optcoord.consensus.names import OBJECTIVES

        table = self.table(value, "gains", "gains")
        out: dict[str, Any] = {}
        for key, raw in table.items():
            at = f"gains.{key}"
            if key == "theorem":
                if raw not in (1, 2) or isinstance(raw, bool):
                    raise self.fail(at, f"expected 1 or 2, got {raw!r}")
                out[key] = raw
            elif key in ("objective", "method"):
                names = OBJECTIVES if key == "objective" else METHODS
                if raw not in names:
                    raise self.fail(at, f"expected one of {', '.join(names)}, got {raw!r}")
                out[key] = raw
            elif key == "margin":
                out[key] = self.number(raw, at, minimum=0.0, strict=True)
                if out[key] >= 1:
                    raise self.fail(at, f"expected a number in (0, 1), got {out[key]:g}")
            elif key in ("horizon", "equal_gain", "u_max"):
                out[key] = self.number(raw, at, minimum=0.0, strict=True)
            else:  # link_cap, link_lower, link_weights: one number or an N x N matrix
                arr = self.array(raw, at, [n, n]) if isinstance(raw, list) else self.number(raw, at)
                low = np.min(arr)
                if (key == "link_lower" and low < 0) or (key != "link_lower" and low <= 0):
                    rel = ">= 0" if key == "link_lower" else "> 0"
                    raise self.fail(at, f"expected numbers {rel}, got {low:g}")
                out[key] = arr
        return out
