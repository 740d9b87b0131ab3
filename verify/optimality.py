"""How close to optimal are the iterates of policy iteration? (report Sec. 5.1, Theorem 3)

The checker takes plain data only: the problem (agents' dynamics as expression strings, the
links, the weights of report (22), the leader), the value bases as strings, the weights of
every iterate, and the references computed elsewhere (best responses, Riccati and Nash
values; see :func:`optcoord.optimal.oracles.references.reference_rows`).  With its own code
(:mod:`verify.expressions`, sympy, scipy's DOP853) it derives for each iterate l, agent i and
initial state x0:

* ``claimed``: the learner's value ``V_{i,l}(x0) = Phi_i(x0)^T theta_{i,l}``;
* ``actual``: the cost J_i of the joint policy ``u_{j} = -1/2 R_j^{-1} g_j^T dV_{j,l}/dx_j``
  from x0, integrated with the running cost of (22) over ``horizon`` (relative tolerance
  1e-12); the running cost left at the end is reported as the tail;
* ``gap = actual - best_response``: agent i's epsilon-Nash gap against the given reference;
* the HJB residual ``H_i = r_i + dV_i/dX . X'`` with every agent at its policy, on sample
  states (max and RMS).

A bug in the learner's costs or dynamics therefore shows here: ``actual`` is computed from the
problem's own strings, not from the learner's model.

Verdicts: ``converged`` (condition "weights stopped": the last change of the weights is
below tolerance; whether the evaluation was solved is policy iteration's own status),
``monotone`` (Theorem 3 (31): claimed
values non-increasing over the iterations), ``nash_gap`` (final gap within tolerance, in both
directions: a best response that costs more than the policy it answers is an inconsistent
reference, not a small gap).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from verify.closed_loop import ClosedLoop
from verify.inputs import InvalidInput
from verify.verdict import Verdict

__all__ = ["AgentComparison", "ClosedLoop", "OptimalityComparison", "compare_iterates"]

FloatArray = NDArray[np.float64]

SOLVED = "Solve_Succeeded"
"""The only IPOPT status a best-response reference counts as solved with."""


@dataclass(frozen=True)
class AgentComparison:
    """One (iterate, agent, initial state)."""

    iteration: int
    agent: int
    state: int
    claimed: float
    actual: float
    best_response: float
    gap: float
    status: str
    tail: float
    best_response_tail: float
    hjb_max: float
    hjb_rms: float
    riccati_best_response: float | None = None
    nash_value: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class OptimalityComparison:
    """All rows, the initial states and the three verdicts."""

    rows: tuple[AgentComparison, ...]
    initial_states: FloatArray
    converged: Verdict
    monotone: Verdict
    nash_gap: Verdict

    def iteration(self, l: int) -> list[AgentComparison]:
        """The rows of iteration number ``l`` (as labelled; 1 is the first iterate)."""
        return [r for r in self.rows if r.iteration == l]


def compare_iterates(
    problem: Mapping[str, Any],
    bases: Sequence[Mapping[str, Any]],
    iterates: Sequence[Sequence[ArrayLike]],
    initial_states: ArrayLike,
    references: Sequence[Mapping[str, Any]],
    *,
    horizon: float = 40.0,
    samples: int = 200,
    gap_tolerance: float = 1e-4,
    tail_tolerance: float = 1e-9,
    change_tolerance: float = 1e-10,
    seed: int = 0,
    iterations: Sequence[int] | None = None,
) -> OptimalityComparison:
    """Compare every iterate with the references (module docstring).

    Parameters
    ----------
    problem, bases : mapping, sequence of mapping
        Plain data, as described in :class:`~verify.closed_loop.ClosedLoop`.
    iterates : per iteration, one theta per agent (e.g. ``[rec.theta for rec in history]``)
    initial_states : (S, N n) array_like
    references : sequence of mapping
        One per (iterate, agent, initial state), in that nesting order, with
        ``best_response`` (NaN when the solve failed), ``status`` (IPOPT's),
        ``best_response_tail`` and optionally ``riccati_best_response`` and ``nash_value``.
    gap_tolerance : float
        Relative: the final iterate passes when ``|gap| <= tol * (1 + best_response)``.
    tail_tolerance : float
        The stated bound on the neglected tail: the running cost left at the end of the
        horizons (of the actual closed loop and of the best response) must be below
        ``tail_tolerance * (1 + best_response)``, else the gap verdict fails and says so.
    iterations : sequence of int, optional
        The iteration number of each iterate (increasing; default 1, 2, ...).  Rows are
        labelled by them; the "weights stopped" verdict needs the last two to be consecutive.
    """
    labels = (
        list(range(1, len(iterates) + 1)) if iterations is None else [int(k) for k in iterations]
    )
    if len(labels) != len(iterates) or any(b <= a for a, b in itertools.pairwise(labels)):
        raise InvalidInput(f"iterations: expected {len(iterates)} increasing numbers, got {labels}")
    loop = ClosedLoop(problem, bases)
    x0s = np.atleast_2d(np.asarray(initial_states, dtype=np.float64))
    dim = loop.state_size
    if x0s.shape[1] != dim:
        raise InvalidInput(f"initial_states: expected rows of {dim} numbers, got {x0s.shape}")
    expected = len(iterates) * loop.n_agents * len(x0s)
    if len(references) != expected:
        raise InvalidInput(f"references: expected {expected} rows, got {len(references)}")
    rng = np.random.default_rng(seed)
    sample_states = _centre(problem, loop) + rng.uniform(-1, 1, (samples, dim))
    rows: list[AgentComparison] = []
    refs = iter(references)
    for l, thetas in zip(labels, iterates, strict=True):
        theta = np.concatenate([np.asarray(t, dtype=np.float64).ravel() for t in thetas])
        if theta.size != sum(loop.sizes):
            raise InvalidInput(f"iterates[{l}]: expected {sum(loop.sizes)} weights")
        hjb = loop.hjb(sample_states, theta)
        runs = [loop.actual_costs(x0, theta, horizon) for x0 in x0s]
        claimed = [loop.values(x0, theta) for x0 in x0s]
        for i in range(loop.n_agents):
            for s in range(len(x0s)):
                ref = next(refs)
                best = float(ref["best_response"])
                solved = ref["status"] == SOLVED and np.isfinite(best)
                actual, tail = runs[s]
                rows.append(
                    AgentComparison(
                        iteration=l,
                        agent=i,
                        state=s,
                        claimed=float(claimed[s][i]),
                        actual=float(actual[i]),
                        best_response=best if solved else float("nan"),
                        gap=float(actual[i] - best) if solved else float("nan"),
                        status=str(ref["status"]),
                        tail=float(tail[i]),
                        best_response_tail=float(ref["best_response_tail"]),
                        hjb_max=float(np.abs(hjb[i]).max()),
                        hjb_rms=float(np.sqrt(np.mean(hjb[i] ** 2))),
                        riccati_best_response=_optional(ref.get("riccati_best_response")),
                        nash_value=_optional(ref.get("nash_value")),
                    )
                )
    return OptimalityComparison(
        rows=tuple(rows),
        initial_states=x0s,
        converged=_converged(iterates, labels, change_tolerance),
        monotone=_monotone(rows, labels),
        nash_gap=_gap_verdict(rows, labels[-1], gap_tolerance, tail_tolerance),
    )


def _centre(problem: Mapping[str, Any], loop: ClosedLoop) -> FloatArray:
    """Where the HJB residuals are sampled around: every agent (and a moving leader) at the
    leader, or the origin (no leader; a game)."""
    if "game" in problem:
        return np.zeros(loop.state_size)
    leader = np.asarray(problem["leader"], dtype=np.float64)
    pinned = np.asarray(problem["pinning"], dtype=np.float64).any()
    moving = problem.get("leader_model") is not None
    rest = leader if (pinned or moving) else np.zeros(loop.n_states)
    return np.asarray(np.tile(rest, loop.state_size // loop.n_states), dtype=np.float64)


def _optional(value: Any) -> float | None:
    return None if value is None else float(value)


def _converged(iterates: Sequence[Sequence[ArrayLike]], labels: list[int], tol: float) -> Verdict:
    if len(iterates) >= 2 and labels[-1] - labels[-2] != 1:
        why = (
            f"the last two iterates given are iterations {labels[-2]} and {labels[-1]}, not "
            "successive ones: the change of one iteration cannot be measured"
        )
        return Verdict(
            "weights stopped", False, None, tol, None, {"reason": why}, why, no_margin=why
        )
    if len(iterates) < 2:
        return Verdict(
            "weights stopped",
            False,
            None,
            tol,
            None,
            {"reason": "fewer than two iterates"},
            "fewer than two iterates",
            no_margin="fewer than two iterates: no change to measure",
        )
    last, prev = iterates[-1], iterates[-2]
    change = max(
        float(np.sum((np.asarray(a) - np.asarray(b)) ** 2)) for a, b in zip(last, prev, strict=True)
    )
    holds = change <= tol
    return Verdict(
        "weights stopped",
        holds,
        tol - change,
        tol,
        {"last_change": change} if holds else None,
        None if holds else {"last_change": change},
        f"last change of the weights {change:.3g} ({'<=' if holds else '>'} {tol:g}; "
        f"iterations {labels[-2]} -> {labels[-1]})",
    )


def _monotone(rows: Sequence[AgentComparison], labels: list[int]) -> Verdict:
    """Theorem 3 (31): claimed V_{i,l+1}(x0) <= V_{i,l}(x0), between the iterates listed (the
    inequality chains, so listed iterates need not be successive)."""
    worst, where = 0.0, None
    by_key = {(r.iteration, r.agent, r.state): r for r in rows}
    before = dict(zip(labels[1:], labels[:-1], strict=True))
    count = len(labels)
    for r in rows:
        if r.iteration == labels[0]:
            continue
        prev = by_key[(before[r.iteration], r.agent, r.state)]
        rise = r.claimed - prev.claimed
        if rise > worst + 1e-12 * (1 + abs(prev.claimed)):
            worst, where = rise, r
    if where is None:
        return Verdict(
            "monotone (Theorem 3)",
            True,
            0.0,
            0.0,
            {"iterations": count},
            None,
            "claimed values never rose over the iterations",
        )
    return Verdict(
        "monotone (Theorem 3)",
        False,
        -worst,
        0.0,
        None,
        {
            "first_iteration": where.iteration,
            "first_agent": where.agent,
            "state": where.state,
            "rise": worst,
        },
        f"V_{{{where.agent},l}} rose by {worst:.3g} at iteration {where.iteration}",
    )


def _unusable(
    final: Sequence[AgentComparison], tail_tol: float
) -> tuple[AgentComparison, dict[str, Any], str] | None:
    """The first row whose gap cannot be judged, with why; in order of precedence."""
    for r in final:
        if not np.isfinite(r.actual):
            return r, {}, f"agent {r.agent}: the closed loop could not be integrated"
    for r in final:
        tail = max(r.tail, r.best_response_tail)
        if r.status == SOLVED and tail > tail_tol * (1 + abs(r.best_response)):
            return (
                r,
                {"tail": tail},
                f"agent {r.agent}: the running cost left at the end of the horizon "
                f"({tail:.3g}) is above the stated bound {tail_tol:g} x (1 + cost): "
                "lengthen the horizon",
            )
    for r in final:
        if r.status != SOLVED:
            return (
                r,
                {"status": r.status},
                f"best response of agent {r.agent} failed: IPOPT {r.status}",
            )
    return None


def _gap_verdict(
    rows: Sequence[AgentComparison], last: int, tol: float, tail_tol: float
) -> Verdict:
    final = [r for r in rows if r.iteration == last]
    name = "epsilon-Nash gap"
    reason = _unusable(final, tail_tol)
    if reason is not None:
        r, extra, message = reason
        where = {"first_agent": r.agent, "state": r.state, **extra}
        return Verdict(name, False, None, tol, None, where, message, no_margin=message)
    margins = [tol * (1 + abs(r.best_response)) - abs(r.gap) for r in final]
    worst = int(np.argmin(margins))
    r = final[worst]
    holds = margins[worst] >= 0
    inconsistent = not holds and r.gap < 0
    return Verdict(
        name,
        holds,
        float(margins[worst]),
        tol,
        {"largest_gap": r.gap, "agent": r.agent} if holds else None,
        None if holds else {"first_agent": r.agent, "state": r.state, "gap": r.gap},
        (
            f"agent {r.agent}, state {r.state}: the best response ({r.best_response:.6g}) costs "
            f"more than the policy it answers ({r.actual:.6g}): the reference does not solve "
            "this problem"
            if inconsistent
            else f"largest gap {r.gap:.3g} (agent {r.agent}, state {r.state}); "
            f"tolerance {tol:g} relative"
        ),
    )
