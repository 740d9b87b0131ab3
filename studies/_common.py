"""Helpers shared by the studies: figures and the summary, written whole or not at all."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from optcoord.consensus.trajectory import Trajectory
from optcoord.io.figures import figure_png
from optcoord.io.staged_output import staged_directory, write_json

__all__ = ["consensus_time", "save_study", "spread_figure"]


def consensus_time(traj: Trajectory, *, fraction: float = 0.01) -> float | None:
    """First time after which the spread (max over coordinates) stays below ``fraction`` of
    its initial value; None if it never does."""
    spread = traj.spread.max(axis=1)
    above = np.flatnonzero(spread > fraction * spread[0])
    if above.size == 0:
        return float(traj.t[0])
    last = int(above[-1])
    if last == spread.size - 1:
        return None
    # the spread is piecewise linear: interpolate the crossing on the last segment above
    t0, t1, s0, s1 = traj.t[last], traj.t[last + 1], spread[last], spread[last + 1]
    level = fraction * spread[0]
    return float(t0 + (s0 - level) * (t1 - t0) / (s0 - s1)) if s0 != s1 else float(t1)


def spread_figure(
    runs: Mapping[str, Trajectory], *, title: str, coordinate_names: tuple[str, ...] = ()
) -> Figure:
    """One panel of states per run and a shared panel of spreads (log scale)."""
    fig = Figure(figsize=(7.5, 2.4 * (len(runs) + 1)))
    axes = fig.subplots(len(runs) + 1, 1, sharex=True, squeeze=False)[:, 0]
    for ax, (name, traj) in zip(axes, runs.items(), strict=False):
        for a in range(traj.x.shape[1]):
            for d in range(traj.x.shape[2]):
                label = f"x{a}" + (f".{coordinate_names[d]}" if coordinate_names else "")
                ax.plot(traj.t, traj.x[:, a, d], linewidth=1.1, label=label)
        ax.set_title(name, fontsize=9)
        ax.set_ylabel("state")
        if traj.x.shape[1] * traj.x.shape[2] <= 8:
            ax.legend(fontsize=6, ncol=4)
    for name, traj in runs.items():
        axes[-1].semilogy(traj.t, np.maximum(traj.spread.max(axis=1), 1e-16), label=name)
    axes[-1].set_ylabel("spread")
    axes[-1].set_xlabel("t (s)")
    axes[-1].legend(fontsize=7)
    axes[0].figure.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def save_study(
    out_dir: str | Path, figures: Mapping[str, Figure], summary: Mapping[str, Any]
) -> Path:
    """Write ``<name>.png`` for each figure and ``summary.json``; returns the directory."""
    with staged_directory(out_dir) as stage:
        for name, fig in figures.items():
            (stage / f"{name}.png").write_bytes(figure_png(fig))
        write_json(stage / "summary.json", summary)
    return Path(out_dir)


def optimality_study(
    out_dir: str | Path, example: str, *, quick: bool, full_information: bool
) -> dict[str, Any]:
    """Policy iteration on a shipped example with several bases, an optimality report each."""
    from optcoord.io.examples import example_path
    from optcoord.io.optimality_report import closed_loop, write_report
    from optcoord.io.problem_file import load_problem
    from optcoord.jobs.optimality import compare_iterates
    from optcoord.optimal.admissibility import default_policies
    from optcoord.optimal.bases import make_basis
    from optcoord.optimal.collocation import CollocationSettings
    from optcoord.optimal.lq_oracles import linear_network
    from optcoord.optimal.network_ocp import NetworkOCP
    from optcoord.optimal.policy_iteration import PISettings, policy_iteration

    problem = load_problem(example_path(example))
    ocp = NetworkOCP.from_problem(problem)
    x0 = np.asarray(problem.initial, dtype=np.float64).ravel()
    policies, why = default_policies(ocp)
    if policies is None:
        raise RuntimeError(f"{example}: {why}")
    cases: dict[str, list[Any]] = {
        "report": [
            make_basis("report", i, ocp.neighbours(i), ocp.n_states) for i in range(ocp.n_agents)
        ],
        "polynomial": [
            make_basis("polynomial", i, ocp.neighbours(i), ocp.n_states)
            for i in range(ocp.n_agents)
        ],
    }
    if full_information:
        everyone = [[j for j in range(ocp.n_agents) if j != i] for i in range(ocp.n_agents)]
        cases["quadratic_full_information"] = [
            make_basis("quadratic", i, everyone[i], ocp.n_states) for i in range(ocp.n_agents)
        ]
    settings = PISettings(
        samples=60 if quick else 200, max_iterations=12 if quick else 40, epsilon=1e-14
    )
    colloc = CollocationSettings(horizon=20 if quick else 30, intervals=100 if quick else 300)
    summary: dict[str, Any] = {"example": example, "x0": x0, "cases": {}}
    lq = linear_network(ocp)
    for name, bases in cases.items():
        result = policy_iteration(ocp, bases, policies, settings=settings)
        iterates = [rec.theta for rec in result.history]
        if quick:
            iterates = iterates[:1] + iterates[-1:]
        comparison = compare_iterates(ocp, bases, iterates, [x0], collocation=colloc, lq=lq)
        data = write_report(
            Path(out_dir) / name, problem.source, result, comparison, closed_loop(ocp, result, x0)
        )
        final = data["iterations"][-1]["agents"]
        summary["cases"][name] = {
            "status": result.status,
            "iterations": result.iterations,
            "final_gaps": [a["gap"] for a in final],
            "final_claimed": [a["claimed"] for a in final],
            "final_actual": [a["actual"] for a in final],
            "final_best_response": [a["best_response"] for a in final],
            "nash_gap_holds": comparison.nash_gap.holds,
            "monotone": comparison.monotone.holds,
        }
    with staged_directory(out_dir) as stage:  # beside the reports, which stay as they are
        write_json(stage / "summary.json", summary)
    return summary
