"""The job behind ``optcoord record``: simulate a problem's agents into a record (docs/records.md).

The agents of the problem file run under their ``policy`` (or the default admissible one that
``optcoord pi`` would use) plus probing noise, on the file's one fixed matrix: each input gets
``noise * sum_{k=1}^{10} sin(w_k t + phi_k)`` with ``w_k`` uniform in [0.5, 20] rad/s and
``phi_k`` uniform in [0, 2 pi), seeded.  Episode 0 starts at the file's ``initial`` states (if
given), the others at states uniform in ``[-s, s]`` with ``s = max(1, max |initial|)``.  The
closed loop is integrated by CasADi's CVODES (tolerances 1e-10) and sampled every ``dt``.

This is how users and tests make records; learning reads nothing but the record and the
problem's network, costs and leader.  A ``[game]`` file's record has one "agent", the shared
state (``x`` of shape (T, 1, n)), and every player's inputs side by side (``u`` of shape
(T, 1, m_1 + ... + m_M)).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from optcoord import limits
from optcoord.errors import SpecError
from optcoord.jobs.contract import Outcome
from optcoord.jobs.families import ProblemFile, family
from optcoord.model.records import Record, from_arrays
from optcoord.optimal.ocp import OptimalControlProblem

__all__ = ["RecordJob", "RecordPlan", "make_record", "prepare_record"]

SINUSOIDS = 10
"""Sinusoids per input in the probing noise."""


@dataclass(frozen=True)
class RecordPlan:
    """What :func:`prepare_record` validated."""

    ocp: OptimalControlProblem
    policies: list[ca.Function]
    origin: str
    episodes: int
    horizon: float
    dt: float
    noise: float
    seed: int


def prepare_record(
    problem: ProblemFile,
    *,
    episodes: int = 1,
    horizon: float = 10.0,
    dt: float = 0.01,
    noise: float = 0.5,
    seed: int = 0,
) -> RecordPlan:
    """Check the settings and the problem before simulating.

    Raises
    ------
    SpecError, LimitError
        Naming the flag or key, or the limit.
    """
    for flag, value, ok in (
        ("--episodes", episodes, episodes >= 1),
        ("--horizon", horizon, math.isfinite(horizon) and horizon > 0),
        ("--dt", dt, math.isfinite(dt) and 0 < dt < horizon),
        ("--noise", noise, math.isfinite(noise) and noise >= 0),
    ):
        if not ok:
            raise SpecError("command line", flag, f"got {value}: see `optcoord record --help`")
    limits.require("horizon", horizon, "horizon (seconds)")
    steps = horizon / dt  # inf for a dt of 5e-324: compared with the limits before any int()
    samples = episodes * (round(steps) + 1) if math.isfinite(steps) else math.inf
    kind = family(problem)
    kind.require_record_size(problem, samples)
    ocp, policies, origin = kind.controlled(problem, "`optcoord record` (it simulates the agents)")
    return RecordPlan(ocp, policies, origin, episodes, horizon, dt, noise, seed)


def _starts(
    problem: ProblemFile,
    ocp: OptimalControlProblem,
    episodes: int,
    rng: np.random.Generator,
) -> list[np.ndarray]:
    """Each episode's network state: the file's ``initial`` first (if given), then uniform in
    [-s, s] with s = max(1, max |initial|); a moving leader starts at x_0(0) every time."""
    size = ocp.state_size - (ocp.n_states if ocp.moving else 0)
    first = None if problem.initial is None else np.asarray(problem.initial, float).ravel()
    spread = max(1.0, float(np.abs(first).max())) if first is not None else 1.0
    return [
        ocp.network_state(
            first if (e == 0 and first is not None) else rng.uniform(-spread, spread, size)
        )
        for e in range(episodes)
    ]


def make_record(problem: ProblemFile, plan: RecordPlan) -> Record:
    """Simulate the plan's episodes; a CVODES failure is a RuntimeError naming the episode."""
    ocp = plan.ocp
    rng = np.random.default_rng(plan.seed)
    sizes = ocp.input_sizes
    freq = rng.uniform(0.5, 20.0, (ocp.n_agents, max(sizes), SINUSOIDS))
    phase = rng.uniform(0.0, 2 * np.pi, (ocp.n_agents, max(sizes), SINUSOIDS))
    x, t_sym = ca.SX.sym("X", ocp.state_size), ca.SX.sym("t")
    inputs = []
    for i, policy in enumerate(plan.policies):
        probe = [
            plan.noise
            * sum(ca.sin(freq[i, j, k] * t_sym + phase[i, j, k]) for k in range(SINUSOIDS))
            for j in range(sizes[i])
        ]
        inputs.append(policy(x) + ca.vertcat(*probe))
    grid = np.arange(round(plan.horizon / plan.dt) + 1) * plan.dt
    flow = ca.integrator(
        "record",
        "cvodes",
        {"x": x, "t": t_sym, "ode": ocp.dynamics(x, inputs)},
        0.0,
        grid[1:],
        {"abstol": 1e-10, "reltol": 1e-10, "show_eval_warnings": False},
    )
    u_of = ca.Function("u", [x, t_sym], [ca.vertcat(*inputs)]).map(grid.size)
    ts, paths, us, ep = [], [], [], []
    for e, start in enumerate(_starts(problem, ocp, plan.episodes, rng)):
        try:
            path = np.asarray(flow(x0=start)["xf"], dtype=np.float64)
        except RuntimeError as exc:
            raise RuntimeError(f"episode {e}: CVODES failed ({str(exc).splitlines()[0]})") from exc
        states = np.column_stack([start, path])  # (state size, T)
        if not np.all(np.isfinite(states)):
            raise RuntimeError(f"episode {e}: the closed loop left the finite numbers")
        us.append(np.asarray(u_of(states, grid.reshape(1, -1)), dtype=np.float64).T)
        paths.append(states.T)
        ts.append(grid)
        ep.append(np.full(grid.size, e))
    arrays = ocp.record_arrays(np.concatenate(ts), np.concatenate(paths), np.concatenate(us))
    return from_arrays({**arrays, "episode": np.concatenate(ep)}, str(Path(problem.source)))


class RecordJob:
    """``record``: options ``episodes``, ``horizon``, ``dt``, ``noise``, ``seed`` (the defaults
    of :func:`prepare_record`) and the destination ``record`` (with ``force``), checked in
    ``prepare`` before any work; ``holds`` unless the simulation left the finite numbers.  The
    outcome's ``result`` is the :class:`~optcoord.model.records.Record`."""

    name = "record"
    writes = True

    def prepare(
        self, problem: ProblemFile, options: Mapping[str, Any]
    ) -> tuple[ProblemFile, RecordPlan, Mapping[str, Any]]:
        from optcoord.io.records import check_destination

        if "record" in options:  # a file to write (a script may keep the record in memory)
            check_destination(options["record"], force=options.get("force", False))
        settings = {
            k: options[k] for k in ("episodes", "horizon", "dt", "noise", "seed") if k in options
        }
        return problem, prepare_record(problem, **settings), options

    def run(
        self,
        plan: tuple[ProblemFile, RecordPlan, Mapping[str, Any]],
        *,
        show_progress: bool = False,
    ) -> Outcome:
        problem, prepared, options = plan
        facts = {"plan": prepared, "options": options}
        try:
            record = make_record(problem, prepared)
        except RuntimeError as exc:
            return Outcome("non_finite", False, str(exc), self.name, False, None, facts)
        return Outcome("recorded", True, "", self.name, True, record, facts)

    def write(self, outcome: Outcome, directory: str | Path) -> str:
        from optcoord.io.records import write_record

        options = outcome.facts["options"]
        if outcome.result is None:
            return ""
        write_record(directory, outcome.result, force=options.get("force", False))
        return ""

    def summary(self, outcome: Outcome) -> dict[str, Any]:
        return {"status": outcome.status, "holds": outcome.holds, "message": outcome.message}

    def lines(self, outcome: Outcome, *, as_json: bool = False) -> list[str]:
        options, plan = outcome.facts["options"], outcome.facts["plan"]
        if outcome.result is None:
            return [f"NON_FINITE: {outcome.message}; nothing written"]
        episodes = plan.episodes
        return [
            f"recorded {episodes} episode(s) of {outcome.result.t.size // episodes} samples",
            f"policy: {plan.origin}; probing amplitude {plan.noise:g}; "
            f"wrote {options.get('record')}",
        ]
