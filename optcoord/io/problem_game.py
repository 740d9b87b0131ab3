"""The ``[game]`` problem file: a shared-state multi-player game (docs/problem-files.md).

A file with a ``[game]`` table describes one state, its drift and a list of players
(:class:`~optcoord.model.game.GameProblem`); it has no ``[network]``.  ``optcoord pi``,
``optcoord optimality`` and ``optcoord record`` read it; every failure is a
:class:`~optcoord.errors.SpecError` naming the file and the key.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from optcoord.io.documents import read_document
from optcoord.io.problem_values import ValueReader
from optcoord.model.expressions import Expression, is_variable_name
from optcoord.model.game import GameProblem, Player

__all__ = ["GAME_SCHEMA", "game_from_dict", "is_game", "load_game"]

GAME_SCHEMA: Mapping[str, frozenset[str]] = {
    "": frozenset({"game"}),
    "game": frozenset({"state", "f", "initial", "params", "players"}),
    "game.players": frozenset({"g", "Q", "R", "policy", "multipliers"}),
}
"""The keys allowed in each table of a game file."""


def is_game(data: Any) -> bool:
    """Whether parsed file contents describe a game (a ``game`` table at the top)."""
    return isinstance(data, Mapping) and "game" in data


def load_game(path: str | Path) -> GameProblem:
    """Read a ``.toml`` or ``.json`` game file (size-checked like every problem file)."""
    return game_from_dict(read_document(path), source=str(path))


def game_from_dict(data: Any, *, source: str = "<dict>") -> GameProblem:
    """A game from the parsed contents of a game file."""
    return _GameReader(source, GAME_SCHEMA).game(data)


class _GameReader(ValueReader):
    def game(self, data: Any) -> GameProblem:
        top = self.table(data, "", "")
        game = self.table(top.get("game"), "game", "game")
        for key in ("state", "f", "players"):
            if key not in game:
                raise self.fail(f"game.{key}", "missing")
        state = self.names(game["state"], "game.state")
        if len(set(state)) != len(state) or any(not is_variable_name(s) for s in state):
            raise self.fail("game.state", "expected distinct variable names (not t or pi)")
        n = len(state)
        params = {}
        for name, value in self.table_of_numbers(game.get("params", {}), "game.params").items():
            if name in state:
                raise self.fail(f"game.params.{name}", "a parameter may not be named as a state")
            params[name] = value
        allowed = frozenset(state) | frozenset(params)
        f = tuple(
            self.expression(e, f"game.f[{i}]", allowed)
            for i, e in enumerate(self.strings(game["f"], "game.f", n))
        )
        raw = game["players"]
        if not isinstance(raw, list) or not raw:
            raise self.fail("game.players", "expected a non-empty list of [[game.players]]")
        widths = [self._width(p, i) for i, p in enumerate(raw)]
        players = tuple(self.player(p, i, n, widths, allowed) for i, p in enumerate(raw))
        initial = self.array(game["initial"], "game.initial", [n]) if "initial" in game else None
        return GameProblem(tuple(state), f, players, initial, params, self.source)

    def table_of_numbers(self, value: Any, key: str) -> dict[str, float]:
        if not isinstance(value, Mapping):
            raise self.fail(key, "expected a table of name = number")
        out = {}
        for name, v in value.items():
            if not is_variable_name(name):
                raise self.fail(f"{key}.{name}", "expected a variable name")
            out[str(name)] = self.number(v, f"{key}.{name}")
        return out

    def _width(self, value: Any, i: int) -> int:
        """m_k: the number of columns of player i's g (checked fully in :meth:`player`)."""
        table = self.table(value, f"game.players[{i}]", "game.players")
        g = table.get("g")
        if not isinstance(g, list) or not g or not isinstance(g[0], list) or not g[0]:
            raise self.fail(f"game.players[{i}].g", "expected n lists of m_k expressions")
        return len(g[0])

    def player(
        self, value: Any, i: int, n: int, widths: list[int], allowed: frozenset[str]
    ) -> Player:
        at = f"game.players[{i}]"
        table = self.table(value, at, "game.players")
        raw_g = table["g"]
        if len(raw_g) != n or any(not isinstance(r, list) or len(r) != widths[i] for r in raw_g):
            raise self.fail(f"{at}.g", f"expected {n} lists of {widths[i]} expressions")
        g = tuple(
            tuple(self.expression(e, f"{at}.g[{a}][{b}]", allowed) for b, e in enumerate(row))
            for a, row in enumerate(raw_g)
        )
        q = self.weight(table.get("Q", 1.0), f"{at}.Q", n, definite=False)
        raw_r = table.get("R", [1.0 if j == i else 0.0 for j in range(len(widths))])
        if not isinstance(raw_r, list) or len(raw_r) != len(widths):
            raise self.fail(f"{at}.R", f"expected {len(widths)} weights R_k1, ..., R_kM")
        r = tuple(
            self.weight(w, f"{at}.R[{j}]", widths[j], definite=j == i) for j, w in enumerate(raw_r)
        )
        policy = None
        if "policy" in table:
            texts = self.strings(table["policy"], f"{at}.policy", widths[i])
            policy = tuple(
                self.expression(e, f"{at}.policy[{b}]", allowed) for b, e in enumerate(texts)
            )
        multipliers: tuple[Expression, ...] = ()
        if "multipliers" in table:
            raw_h = table["multipliers"]
            if not isinstance(raw_h, list):
                raise self.fail(f"{at}.multipliers", "expected a list of expressions")
            multipliers = tuple(
                self.expression(e, f"{at}.multipliers[{b}]", allowed) for b, e in enumerate(raw_h)
            )
        return Player(g, np.asarray(q, dtype=np.float64), r, policy, multipliers)
