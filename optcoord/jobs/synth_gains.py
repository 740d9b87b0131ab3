"""The job behind ``optcoord synth gains``: problem file -> gains + simulation -> verdicts -> run
directory (docs/run-directory.md).

Also used by the studies and by :mod:`optcoord.jobs.check_gains`.  The checks come from
:mod:`verify` and see only the numbers the run wrote.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp
import sympy
from matplotlib.figure import Figure
from numpy.typing import NDArray

from optcoord.consensus.gains import GainSettings, GainSynthesizer
from optcoord.consensus.simulation import simulate_event_driven
from optcoord.consensus.trajectory import Trajectory
from optcoord.errors import SpecError
from optcoord.io.figures import figure_png
from optcoord.io.run_directory import write_run_files
from optcoord.io.staged_output import staged_directory
from optcoord.jobs.contract import Outcome, following, reached_bar
from optcoord.model.network import SwitchingSequence
from optcoord.model.problem import MultiagentProblem
from verify.filippov import check_tied_extremes
from verify.gain_conditions import check_gain_conditions
from verify.lyapunov import check_sign_consensus_lyapunov
from verify.run_consistency import check_run_consistency
from verify.verdict import Verdict

__all__ = [
    "CONSENSUS_TOLERANCE",
    "SignConsensusPlan",
    "SignConsensusRun",
    "SynthGainsJob",
    "choose_theorem",
    "default_horizon",
    "instant_matrices",
    "prepare_sign_consensus",
    "run_consistency",
    "run_plan",
    "run_sign_consensus",
    "verify_trajectory",
    "write_run",
]

CONSENSUS_TOLERANCE = 1e-6
"""Consensus is reached when the spread is at most this times (1 + the initial spread)."""


@dataclass(frozen=True)
class SignConsensusRun:
    """A closed-loop run with its verdicts."""

    trajectory: Trajectory
    theorem: int
    objective: str
    gain_conditions: Verdict
    lyapunov: Verdict
    consistency: Verdict
    filippov: Verdict | None = None
    """Proof point (a) for every Filippov solution through the tied extremes
    (:func:`verify.filippov.check_tied_extremes`): computed for a trusted Theorem 1 run whose
    proof points fail on the simulated solution, to tell the proof's step failing for a genuine
    solution from the simulated solution's choice; None otherwise.  Not part of ``holds``."""

    @property
    def holds(self) -> bool:
        """The run completed, is a solution of its closed loop, and both verdicts hold."""
        return (
            self.trajectory.success
            and self.consistency.holds
            and self.gain_conditions.holds
            and self.lyapunov.holds
        )


def require_single_integrators(problem: MultiagentProblem) -> np.ndarray:
    """The initial states, after checking every agent is ``x' = u`` (report (8))."""
    if not problem.agents or problem.initial is None:
        raise SpecError(problem.source, "agents", "sign consensus needs [[agents]] with `initial`")
    problem.require_models("sign consensus")
    checked: set[int] = set()
    for i, agent in enumerate(problem.agents):
        if id(agent) in checked:  # `count` repeats one model: check it once
            continue
        checked.add(id(agent))
        _, _, f, g = agent.sympy_model()
        if (
            agent.n_states != agent.n_inputs
            or any(sympy.simplify(e) != 0 for e in f)
            or sympy.simplify(g - sympy.eye(agent.n_states)) != sympy.zeros(*g.shape)
        ):
            raise SpecError(
                problem.source,
                f"agents[{i}]",
                "sign consensus (report (8)) needs single integrators x' = u (f = 0, g = identity)",
            )
    return np.asarray(problem.initial, dtype=np.float64)


def choose_theorem(problem: MultiagentProblem, theorem: int | None) -> int:
    """The theorem of a run: ``theorem`` if given, else ``[gains] theorem``, else 2 on a network
    with delays and 1 without.

    Theorem 1 assumes no delays (report (12)): asked for on a network with delays it is refused,
    since its conditions (13)-(15) would be checked on gains that must satisfy (17)-(19).

    Raises
    ------
    SpecError
        ``--theorem`` (or ``gains.theorem``) 1 on a network with delays.
    """
    given = theorem if theorem is not None else problem.gains.get("theorem")
    delay = problem.network.delay_bound
    if given is None:
        return 2 if delay > 0 else 1
    if int(given) == 1 and delay > 0:
        key = "--theorem" if theorem is not None else "gains.theorem"
        raise SpecError(
            problem.source,
            key,
            f"the network has delays up to {delay:g} s; Theorem 1 assumes none: use --theorem 2",
        )
    return int(given)


def default_horizon(problem: MultiagentProblem) -> float:
    """``[gains] horizon``, else 100 dwell periods of the list."""
    explicit = problem.gains.get("horizon")
    if explicit is not None:
        return float(explicit)
    return problem.network.t0 + 100.0 * float(problem.network.dwell.sum())


@dataclass(frozen=True)
class SignConsensusPlan:
    """What :func:`prepare_sign_consensus` validated: everything a run needs before it starts."""

    x0: NDArray[np.float64]
    synthesizer: GainSynthesizer
    settings: GainSettings
    theorem: int
    horizon: float


def prepare_sign_consensus(
    problem: MultiagentProblem,
    *,
    theorem: int | None = None,
    objective: str | None = None,
    horizon: float | None = None,
) -> SignConsensusPlan:
    """Validate a sign-consensus run before any work: the agents, the [gains] settings, the
    horizon, and the switching instants it implies against the limits in force.

    Raises
    ------
    SpecError, LimitError
        Naming the key (``gains.margin``, ``--horizon``) or the limit.
    """
    x0 = require_single_integrators(problem)
    options = dict(problem.gains)
    chosen_theorem = choose_theorem(problem, theorem)
    options.pop("theorem", None)
    options.pop("horizon", None)
    if objective is not None:
        options["objective"] = objective
    try:
        settings = GainSettings(**options)
        synth = GainSynthesizer(problem.network, theorem=chosen_theorem, settings=settings)
    except ValueError as exc:
        key, _, text = str(exc).partition(": ")
        raise SpecError(problem.source, f"gains.{key}", text) from exc
    end = default_horizon(problem) if horizon is None else horizon
    if not math.isfinite(end) or end <= problem.network.t0:
        raise SpecError(
            problem.source,
            "--horizon",
            f"expected a time after t0 = {problem.network.t0:g} s, got {end}",
        )
    problem.network.switching_times(end)  # the horizon and instant limits, before simulating
    return SignConsensusPlan(x0, synth, settings, chosen_theorem, end)


def run_sign_consensus(
    problem: MultiagentProblem,
    *,
    theorem: int | None = None,
    objective: str | None = None,
    horizon: float | None = None,
    progress: Callable[[float], None] | None = None,
) -> SignConsensusRun:
    """Synthesise gains at every switching instant, simulate exactly, and check the result."""
    plan = prepare_sign_consensus(problem, theorem=theorem, objective=objective, horizon=horizon)
    return run_plan(problem, plan, progress=progress)


def run_plan(
    problem: MultiagentProblem,
    plan: SignConsensusPlan,
    *,
    progress: Callable[[float], None] | None = None,
) -> SignConsensusRun:
    """The run of a prepared plan (:func:`prepare_sign_consensus`)."""
    traj = simulate_event_driven(
        problem.network, plan.x0, plan.synthesizer, horizon=plan.horizon, progress=progress
    )
    mats = instant_matrices(problem, traj.matrix_index)
    gains, lyapunov = verify_trajectory(
        problem.network, traj.t, traj.x, traj.switch_times, mats, traj.alpha, theorem=plan.theorem
    )
    consistency = run_consistency(problem, traj.t, traj.x, traj.switch_times, traj.alpha)
    filippov = None
    if plan.theorem == 1 and consistency.holds and not lyapunov.holds:
        filippov = check_tied_extremes(traj.t, traj.x, traj.switch_times, traj.alpha)
    return SignConsensusRun(
        trajectory=traj,
        theorem=plan.theorem,
        objective=plan.settings.objective,
        gain_conditions=gains,
        lyapunov=lyapunov,
        consistency=consistency,
        filippov=filippov,
    )


def verify_trajectory(
    sequence: SwitchingSequence,
    t: np.ndarray,
    x: np.ndarray,
    switch_times: np.ndarray,
    matrices: Sequence[Any],
    alpha: Sequence[Any],
    *,
    theorem: int,
) -> tuple[Verdict, Verdict]:
    """The two independent verdicts on a sign-consensus run: the Theorem 1/2 gain conditions
    and the Lyapunov checks (with the delay window r under Theorem 2)."""
    r = sequence.delay_bound if theorem == 2 else 0.0
    return (
        check_gain_conditions(
            t,
            x,
            switch_times,
            matrices,
            alpha,
            dwell_upper=sequence.dwell_upper,
            delay=sequence.delay_given,
            theorem=theorem,
        ),
        check_sign_consensus_lyapunov(t, x, switch_times, matrices, delay_bound=r),
    )


def run_consistency(
    problem: MultiagentProblem,
    t: np.ndarray,
    x: np.ndarray,
    switch_times: np.ndarray,
    alpha: Sequence[Any],
) -> Verdict:
    """Is ``x`` the closed loop of the problem under ``alpha``, on its schedule, from its
    initial states?  The problem's side as plain data for the checker."""
    net = problem.network
    initial = require_single_integrators(problem)
    return check_run_consistency(
        t,
        x,
        switch_times,
        alpha,
        schedule=net.switching_times(float(t[-1])),
        initial=initial,
        delay=net.delay_given,
    )


def instant_matrices(problem: MultiagentProblem, index: np.ndarray) -> list[sp.csr_array]:
    """The matrices S(t_k) of the problem's network at the given sequence indices (sparse)."""
    mats = problem.network.sparse_matrices()
    return [mats[int(i)] for i in index]


def write_run(
    out_dir: str | Path, problem: MultiagentProblem, run: SignConsensusRun
) -> dict[str, Any]:
    """Write run.npz, run.json and run.png, whole or not at all; returns the run.json data."""
    traj = run.trajectory
    info = {
        "problem": problem.source,
        "theorem": run.theorem,
        "objective": run.objective,
        "status": traj.status,
        "success": traj.success,
        "message": traj.message,
        "events": traj.events,
        "horizon": traj.horizon,
        "final_state": traj.x[-1],
        "spread_final": traj.spread[-1],
        "spread_initial": traj.spread[0],
        "gain_statuses": sorted({r.status for r in traj.gain_results}),
        "gain_conditions": run.gain_conditions.to_dict(),
        "lyapunov": run.lyapunov.to_dict(),
        "consistency": run.consistency.to_dict(),
        "filippov": None if run.filippov is None else run.filippov.to_dict(),
        "holds": run.holds,
    }
    with staged_directory(out_dir) as stage:
        write_run_files(
            stage,
            t=traj.t,
            x=traj.x,
            switch_times=traj.switch_times,
            matrix_index=traj.matrix_index,
            alpha=traj.alpha,
            info=info,
        )
        title = (
            "standard gains (11), which ignore the theorem"
            if run.objective == "standard"
            else f"Theorem {run.theorem} gains, objective {run.objective}"
        )
        (stage / "run.png").write_bytes(figure_png(plot_run(traj, title=title)))
    return json.loads(json.dumps(info, default=str))


PLOTTED_AGENTS = 50
"""The most agents drawn in ``run.png``; a larger network shows this many, evenly spaced."""


def plot_run(traj: Trajectory, *, title: str = "") -> Figure:
    """States over time per coordinate (at most :data:`PLOTTED_AGENTS` agents, evenly
    spaced, with the envelope max/min over all agents), and the spread on a log scale."""
    dims, n = traj.x.shape[2], traj.x.shape[1]
    shown = np.unique(np.linspace(0, n - 1, min(n, PLOTTED_AGENTS)).round().astype(int))
    fig = Figure(figsize=(7.0, 2.6 * (dims + 1)))
    axes = fig.subplots(dims + 1, 1, sharex=True, squeeze=False)[:, 0]
    for d in range(dims):
        for a in shown:
            axes[d].plot(traj.t, traj.x[:, a, d], label=f"agent {a}", linewidth=1.2)
        if shown.size < n:
            for edge in (traj.x[:, :, d].max(axis=1), traj.x[:, :, d].min(axis=1)):
                axes[d].plot(traj.t, edge, color="black", linewidth=0.8)
            note = f"{shown.size} of {n} agents; black: max and min of all"
            axes[d].text(0.99, 0.97, note, transform=axes[d].transAxes, ha="right", va="top")
        axes[d].set_ylabel(f"x (coordinate {d})" if dims > 1 else "x")
    if traj.x.shape[1] <= 10:
        axes[0].legend(fontsize=7, ncol=min(5, traj.x.shape[1]))
    spread = traj.spread.max(axis=1)
    axes[-1].semilogy(traj.t, np.maximum(spread, 1e-16), color="black")
    axes[-1].set_ylabel("spread max - min")
    axes[-1].set_xlabel("t (s)")
    if title:
        axes[0].set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


class SynthGainsJob:
    """``synth gains`` (:mod:`optcoord.jobs.contract`): options ``theorem``, ``objective``,
    ``horizon``; ``holds`` is :attr:`SignConsensusRun.holds`."""

    name = "synth_gains"
    writes = True

    def prepare(
        self, problem: MultiagentProblem, options: Mapping[str, Any]
    ) -> tuple[MultiagentProblem, SignConsensusPlan]:
        plan = prepare_sign_consensus(
            problem,
            theorem=options.get("theorem"),
            objective=options.get("objective"),
            horizon=options.get("horizon"),
        )
        return problem, plan

    def run(
        self, plan: tuple[MultiagentProblem, SignConsensusPlan], *, show_progress: bool = False
    ) -> Outcome:
        problem, prepared = plan
        shape = "{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s [{elapsed}<{remaining}]"
        with following(
            show_progress, "simulating", "s", total=prepared.horizon, bar_format=shape
        ) as bar:
            run = run_plan(problem, prepared, progress=reached_bar(bar))
        traj = run.trajectory
        verdicts = {
            "gain_conditions": run.gain_conditions,
            "lyapunov": run.lyapunov,
            "consistency": run.consistency,
            **({} if run.filippov is None else {"filippov": run.filippov}),
        }
        facts = {"problem": problem}
        return Outcome.of(
            self.name, traj, holds=run.holds, verdicts=verdicts, result=run, facts=facts
        )

    def write(self, outcome: Outcome, directory: str | Path) -> str:
        write_run(directory, outcome.facts["problem"], outcome.result)
        return f"wrote {directory}/run.npz, run.json, run.png"

    def summary(self, outcome: Outcome) -> dict[str, Any]:
        """The campaign row's columns: the four kinds of answer apart (docs/campaigns.md)."""
        run = outcome.result
        traj = run.trajectory
        spread = np.asarray(traj.spread, dtype=np.float64).max(axis=1)  # the worst coordinate
        tol = CONSENSUS_TOLERANCE * (1.0 + float(spread[0]))
        within = np.flatnonzero(spread <= tol)
        margin = run.gain_conditions.margin  # the checker's: margin and hypotheses agree
        half = min(int(np.searchsorted(traj.t, traj.t[-1] / 2)), spread.size - 1)
        return {
            "status": traj.status,
            "holds": outcome.holds,
            "trusted": bool(traj.success and run.consistency.holds),
            "hypotheses": bool(run.gain_conditions.holds),
            "reached": bool(spread[-1] <= tol),
            "proof_points": bool(run.lyapunov.holds),
            "proof_genuine_failure": bool(run.filippov is not None and not run.filippov.holds),
            "margin": float(margin) if margin is not None else math.nan,
            "spread_final": float(spread[-1]),
            "spread_half": float(spread[half]),
            "t_converged": float(traj.t[within[0]]) if within.size else math.nan,
            "message": traj.message,
            "verdicts": {k: v.to_dict() for k, v in outcome.verdicts.items()},
        }

    def lines(self, outcome: Outcome, *, as_json: bool = False) -> list[str]:
        run = outcome.result
        out = [f"{run.trajectory.message}; final spread {np.asarray(run.trajectory.spread[-1])}"]
        for v in (run.gain_conditions, run.lyapunov, run.consistency):
            out.append(("HOLDS: " if v.holds else "VIOLATED: ") + v.message)
        if run.filippov is not None:  # why the proof points failed: the proof, or the choice made
            note = "NOTE: " if run.filippov.holds else "PROOF STEP FAILS: "
            out.append(note + run.filippov.message)
        if not run.trajectory.success:
            out.append(f"STOPPED: {run.trajectory.status}: {run.trajectory.message}")
        return out
