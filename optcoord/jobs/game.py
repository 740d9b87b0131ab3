"""Policy iteration and its references for a shared-state game (a ``[game]`` file).

The same machinery as a network's (:mod:`optcoord.jobs.pi`, :mod:`optcoord.jobs.optimality`)
on a :class:`~optcoord.optimal.game_ocp.GameOCP`: one value basis per player over the whole
state, the file's ``policy`` or a default admissible ``u_k = -c g_k(x)^T x``, and - when f is
linear and every g_k constant - the coupled-Riccati Nash equilibrium as the LQ reference.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np
import sympy

from optcoord.errors import DimensionError, SpecError
from optcoord.io.records import read_record
from optcoord.model.game import GameProblem
from optcoord.optimal.admissibility import default_game_policies
from optcoord.optimal.bases import GAME_BASES, Basis, game_basis
from optcoord.optimal.game_ocp import GameOCP
from optcoord.optimal.lq_games import LQGame
from optcoord.optimal.off_policy import (
    OffPolicyResult,
    OffPolicySettings,
    numeric_policy,
    off_policy_iteration,
)
from optcoord.optimal.pi_settings import PISettings
from optcoord.optimal.policy_iteration import PIResult, policy_iteration
from optcoord.optimal.residuals import Residuals

__all__ = ["game_bases", "game_policies", "learn_game_from_record", "linear_game", "run_game_pi"]


def run_game_pi(
    game: GameProblem,
    *,
    method: str = "model",
    basis: str = "quadratic",
    on_iteration: Callable[[int, float], None] | None = None,
) -> tuple[PIResult, str]:
    """Policy iteration on the coupled HJ equations of a game's players; the result and a
    sentence on where the initial policy came from.  ``on_iteration(l, change)`` after each
    iteration (a progress bar)."""
    ocp = GameOCP(game)
    bases = game_bases(game, basis)
    policies, origin = game_policies(game, ocp, bases)
    if policies is None:
        return PIResult("not_admissible", False, origin, (), 0, (), tuple(bases)), origin
    settings = PISettings(method=method)
    result = policy_iteration(ocp, bases, policies, settings=settings, progress=on_iteration)
    return result, origin


def game_bases(game: GameProblem, basis: str = "quadratic") -> list[Basis]:
    """One value basis of the named kind per player, over the whole state."""
    if basis not in GAME_BASES:
        raise SpecError(
            game.source, "--basis", f"a game's players use one of {', '.join(GAME_BASES)}"
        )
    return [game_basis(basis, k, game.state) for k in range(game.n_players)]


def game_policies(
    game: GameProblem, ocp: GameOCP, bases: list[Basis] | None = None
) -> tuple[list[ca.Function] | None, str]:
    """The players' ``policy`` from the file, else the default admissible one; ``None`` with
    the reason when there is none."""
    policies = ocp.policy_functions()
    if policies is not None:
        return policies, "the problem file's `policy`"
    return default_game_policies(ocp, Residuals(ocp, bases or game_bases(game)))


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


def learn_game_from_record(
    game: GameProblem,
    record_path: str | Path,
    *,
    basis: str = "quadratic",
    settings: OffPolicySettings | None = None,
) -> tuple[OffPolicyResult, str]:
    """Off-policy learning of every player's value and policy from a record of the game
    (``optcoord record`` writes one): neither f nor any g_k is read, only the costs; the
    players' ``multipliers`` (all of them, in every regression) let g_j^T dV_k/dx be
    represented when some g_j depends on the state.

    Raises
    ------
    SpecError
        For a record that cannot be read or does not fit the game, or no admissible policy.
    """
    ocp = GameOCP(game)
    bases = game_bases(game, basis)
    policies, origin = game_policies(game, ocp, bases)
    if policies is None:
        raise SpecError(game.source, "game.players", f"no admissible policy: {origin}")
    record = read_record(record_path)
    x, _, _ = game.sympy_model()
    table = {s: x[k] for k, s in enumerate(game.state)}
    table.update({k: sympy.Float(v) for k, v in game.params.items()})
    extra = [e.to_sympy(table) for p in game.players for e in p.multipliers]
    try:
        result = off_policy_iteration(
            record,
            ocp,
            bases,
            [numeric_policy(f) for f in policies],
            settings,
            multipliers=[extra] * game.n_players,
        )
    except DimensionError as exc:
        raise SpecError(record.source, "u", str(exc)) from exc
    return result, origin
