"""The job behind ``optcoord formation``: run a ``[formation]`` file's law, check it, write it.

* ``sign``: the linearised sign law (57)-(58) with Theorem 1 gains at every switching instant
  (:func:`optcoord.apps.formation.sign_formation`: exact event-driven simulation of the error
  coordinates).  Verdicts: the gain conditions (13)-(15) and the Lyapunov checks on the error
  coordinates (as ``synth gains``), and the shape at the end.
* ``chained``: Theorem 5, the chained form with distributed observers
  (:func:`optcoord.apps.formation.chained_formation`, rebased on the estimated heading).
  Verdicts: the observer gains (12)-(13) at every sampling instant, and the shape at the end,
  measured from the leader.

The shape is checked by :func:`verify.formation.check_shape` within ``tolerance`` (default
1e-6 of the shape's size, at least 1e-6: the exact simulation reaches the sign law's shape in
finite time; the chained law converges asymptotically and usually needs a looser one).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from optcoord.apps.formation import (
    ChainedFormationRun,
    FormationRun,
    MovingFrame,
    chained_formation,
    sign_formation,
)
from optcoord.consensus.gain_settings import GainSettings
from optcoord.errors import SpecError
from optcoord.jobs.contract import Outcome, following, reached_bar
from optcoord.model.applications import FormationProblem
from verify.formation import check_shape
from verify.observers import check_observer_gains
from verify.verdict import Verdict

__all__ = ["FormationJob", "FormationPlan", "formation_poses", "prepare_formation"]

FloatArray = np.ndarray


@dataclass(frozen=True)
class FormationPlan:
    """What :func:`prepare_formation` validated."""

    problem: FormationProblem
    horizon: float
    tolerance: float
    settings: GainSettings | None


def prepare_formation(
    problem: FormationProblem, *, horizon: float | None = None, tolerance: float | None = None
) -> FormationPlan:
    """Check the options and the gain settings before any work.

    Raises
    ------
    SpecError
        Naming the flag or the key.
    """
    end = problem.horizon if horizon is None else horizon
    if not (math.isfinite(end) and end > 0):
        raise SpecError("command line", "--horizon", f"expected a time > 0 s, got {end}")
    scale = max(1.0, float(np.abs(problem.offsets).max()))
    tol = 1e-6 * scale if tolerance is None else tolerance
    if not (math.isfinite(tol) and tol > 0):
        raise SpecError("command line", "--tolerance", f"expected a number > 0, got {tol}")
    settings = None
    if problem.law == "sign":
        options = {k: v for k, v in problem.gains.items() if k not in ("theorem", "horizon")}
        try:
            settings = GainSettings(**options)
        except ValueError as exc:
            key, _, text = str(exc).partition(": ")
            raise SpecError(problem.source, f"gains.{key}", text) from exc
        problem.network.switching_times(end)  # the instant limits, before simulating
    else:
        steps = end / problem.sample_time
        if steps > 1e6:
            raise SpecError(
                problem.source, "formation.sample_time", f"{steps:.3g} steps: at most 1e6"
            )
    return FormationPlan(problem, end, tol, settings)


def _frame(problem: FormationProblem) -> MovingFrame:
    return MovingFrame.straight(problem.start, problem.velocity, problem.heading)


def _run_sign(plan: FormationPlan, bar: Any) -> tuple[FormationRun, dict[str, Verdict]]:
    from optcoord.jobs.synth_gains import verify_trajectory

    p = plan.problem
    th0 = p.initial[:, 2]
    z0 = p.initial[:, :2] + p.radius * np.column_stack([np.cos(th0), np.sin(th0)])
    run = sign_formation(
        p.network,
        _frame(p),
        [(0.0, p.offsets)],
        z0,
        th0,
        horizon=plan.horizon,
        radius=p.radius,
        settings=plan.settings,
        progress=reached_bar(bar),
    )
    traj = run.trajectories[0]
    mats = p.network.sparse_matrices()
    gains, lyapunov = verify_trajectory(
        p.network,
        traj.t,
        traj.x,
        traj.switch_times,
        [mats[int(i)] for i in traj.matrix_index],
        traj.alpha,
        theorem=1,
    )
    shape = check_shape(run.z[-1], p.offsets, p.frame_heading, tolerance=plan.tolerance)
    return run, {"gain_conditions": gains, "lyapunov": lyapunov, "shape": shape}


def _leader(problem: FormationProblem) -> Any:
    start, v, heading = problem.start, problem.velocity, problem.frame_heading
    return lambda t: np.array([*(start + v * t), heading])


def _run_chained(plan: FormationPlan, bar: Any) -> tuple[ChainedFormationRun, dict[str, Verdict]]:
    p = plan.problem
    sees = np.zeros(p.n_agents, dtype=bool)
    sees[list(p.informed)] = True
    rates = float(np.abs(p.velocity).max())  # |x_0'|, |y_0'|; th_0' = 0 on a straight path
    run = chained_formation(
        p.network,
        _leader(p),
        rates,
        sees,
        p.offsets,
        p.initial,
        sample_time=p.sample_time,
        a2=p.a2,
        horizon=plan.horizon,
        rebase=True,
        observer_margin=p.observer_margin,
        progress=reached_bar(bar),
    )
    observers = check_observer_gains(
        run.observer_gains, run.leader_gains, run.sees_leader, run.leader_rates
    )
    final = run.poses[-1, :, :2] - run.leader[-1, :2]
    shape = check_shape(
        final, p.offsets, float(run.leader[-1, 2]), tolerance=plan.tolerance, anchored=True
    )
    return run, {"observers": observers, "shape": shape}


def formation_poses(run: FormationRun | ChainedFormationRun, radius: float) -> FloatArray:
    """(T, N, 3) poses (x, y, theta) of a run: the sign law's off-centre points moved back by
    R along the heading."""
    if isinstance(run, ChainedFormationRun):
        return np.asarray(run.poses)
    th = run.theta
    xy = run.z - radius * np.stack([np.cos(th), np.sin(th)], axis=-1)
    return np.concatenate([xy, th[..., None]], axis=-1)


class FormationJob:
    """``formation``: options ``horizon`` and ``tolerance`` (:func:`prepare_formation`);
    ``holds`` when the run completed and every verdict holds.  ``write`` gives
    formation.json, formation.png and poses.npz (a record: the poses as states, the
    unicycle inputs that move each sample's pose to the next)."""

    name = "formation"
    writes = True

    def prepare(self, problem: FormationProblem, options: Mapping[str, Any]) -> FormationPlan:
        return prepare_formation(
            problem, horizon=options.get("horizon"), tolerance=options.get("tolerance")
        )

    def run(self, plan: FormationPlan, *, show_progress: bool = False) -> Outcome:
        law = _run_sign if plan.problem.law == "sign" else _run_chained
        with following(show_progress, "simulating", "s", total=plan.horizon) as bar:
            run, verdicts = law(plan, bar)
        holds = bool(run.success and all(v.holds for v in verdicts.values()))
        poses = formation_poses(run, plan.problem.radius)
        facts = {"plan": plan, "poses": poses, "t": np.asarray(run.t)}
        return Outcome.of(self.name, run, holds=holds, verdicts=verdicts, facts=facts)

    def write(self, outcome: Outcome, directory: str | Path) -> str:
        from optcoord.io.application_runs import write_application_run

        plan: FormationPlan = outcome.facts["plan"]
        write_application_run(
            directory,
            "formation",
            self.summary(outcome),
            outcome.facts["t"],
            outcome.facts["poses"],
            plot_formation(plan, outcome),
        )
        return f"wrote {directory}/formation.json, formation.png, poses.npz"

    def summary(self, outcome: Outcome) -> dict[str, Any]:
        plan: FormationPlan = outcome.facts["plan"]
        return {
            "status": outcome.status,
            "holds": outcome.holds,
            "message": outcome.message,
            "law": plan.problem.law,
            "reached": outcome.verdicts["shape"].holds,  # the campaign row's columns
            "spread_final": _shape_error(outcome.verdicts["shape"]),
            "verdicts": {k: v.to_dict() for k, v in outcome.verdicts.items()},
        }

    def lines(self, outcome: Outcome, *, as_json: bool = False) -> list[str]:
        plan: FormationPlan = outcome.facts["plan"]
        out = [f"{plan.problem.law} law: {outcome.message}"]
        for v in outcome.verdicts.values():
            out.append(("HOLDS: " if v.holds else "VIOLATED: ") + v.message)
        if not outcome.success:
            out.append(f"STOPPED: {outcome.status}: {outcome.message}")
        return out


def plot_formation(plan: FormationPlan, outcome: Outcome) -> Figure:
    """The robots' paths, the shape at the end (dots) and where the shape asked them to be
    (rings, placed on the robots' mean), and the shape error over time."""
    p = plan.problem
    poses, t = outcome.facts["poses"], outcome.facts["t"]
    run = outcome.result
    fig = Figure(figsize=(8, 7))
    ax_path, ax_err = fig.subplots(2, 1, gridspec_kw={"height_ratios": [2, 1]})
    for i in range(p.n_agents):
        ax_path.plot(poses[:, i, 0], poses[:, i, 1], linewidth=0.9, label=f"robot {i}")
    ax_path.plot(poses[-1, :, 0], poses[-1, :, 1], "ko", markersize=4)
    ax_path.plot(poses[0, :, 0], poses[0, :, 1], "k^", markersize=4)
    heading = p.frame_heading if isinstance(run, FormationRun) else float(run.leader[-1, 2])
    c, s = math.cos(heading), math.sin(heading)
    placed = p.offsets @ np.array([[c, s], [-s, c]])
    target = placed + (poses[-1, :, :2] - placed).mean(axis=0)
    ax_path.plot(target[:, 0], target[:, 1], "o", markerfacecolor="none", color="tab:red")
    ax_path.set_aspect("equal")
    ax_path.legend(fontsize=7, ncol=4)
    ax_path.set_title(f"{p.law} law: start (triangles), end (dots), shape (rings)", fontsize=9)
    errors = np.asarray(run.formation_error)
    ax_err.semilogy(t, np.maximum(errors, 1e-16), color="black")
    ax_err.axhline(plan.tolerance, color="tab:red", linewidth=0.8, linestyle="--")
    ax_err.set_xlabel("t (s)")
    ax_err.set_ylabel("shape error")
    fig.tight_layout()
    return fig


def _shape_error(verdict: Verdict) -> float:
    """The shape error a :func:`~verify.formation.check_shape` verdict measured."""
    evidence = verdict.witness if verdict.holds else verdict.counterexample
    return float((evidence or {})["shape_error"])
