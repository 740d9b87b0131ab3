"""Helpers shared by the studies: figures and the summary, written whole or not at all."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from optcoord.consensus.trajectory import Trajectory
from optcoord.io.figures import figure_png
from optcoord.io.staged_output import staged_directory, write_json

__all__ = ["Claim", "consensus_time", "save_study", "spread_figure", "write_study"]


@dataclass(frozen=True)
class Claim:
    """What the report states, whether this study expects to reproduce it, what it measured.

    ``expected`` is False only for a statement the study declares it cannot reproduce, with
    ``why`` (a documented defect of the text or a reading in the docs).  The claim *agrees*
    when the measurement matches the declaration; ``optcoord study`` exits 1 otherwise.
    ``note`` explains a measured figure that reads like a failure but is not one.
    """

    statement: str
    source: str
    reproduced: bool
    measured: str
    expected: bool = True
    why: str = ""
    note: str = ""

    @property
    def agrees(self) -> bool:
        return self.reproduced == self.expected

    def to_dict(self) -> dict[str, Any]:
        return {
            "statement": self.statement,
            "source": self.source,
            "expected": self.expected,
            "reproduced": self.reproduced,
            "agrees": self.agrees,
            "measured": self.measured,
            "why": self.why,
            "note": self.note,
        }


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
    out_dir: str | Path,
    figures: Mapping[str, Figure],
    summary: dict[str, Any],
    claims: Sequence[Claim],
) -> Path:
    """Add the claims to ``summary`` and write ``<name>.png`` for each figure and
    ``summary.json``; returns the directory."""
    with staged_directory(out_dir) as stage:
        write_study(stage, figures, summary, claims)
    return Path(out_dir)


def write_study(
    directory: Path, figures: Mapping[str, Figure], summary: dict[str, Any], claims: Sequence[Claim]
) -> None:
    """What :func:`save_study` writes, into a directory already staged (a study that writes
    more than its figures and summary stages its whole directory itself)."""
    if not claims:
        raise ValueError("a study declares at least one claim of the report")
    summary["claims"] = [c.to_dict() for c in claims]
    for name, fig in figures.items():
        (directory / f"{name}.png").write_bytes(figure_png(fig))
    write_json(directory / "summary.json", summary)


def optimality_study(
    out_dir: str | Path, example: str, *, quick: bool, full_information: bool
) -> dict[str, Any]:
    """Policy iteration on a shipped example with several bases, an optimality report each."""
    from optcoord.io.examples import example_path
    from optcoord.io.problem_file import load_problem
    from optcoord.optimal.admissibility import default_policies
    from optcoord.optimal.network_ocp import NetworkOCP

    problem = load_problem(example_path(example))
    ocp = NetworkOCP.from_problem(problem)
    x0 = np.asarray(problem.initial, dtype=np.float64).ravel()
    policies, why = default_policies(ocp)
    if policies is None:
        raise RuntimeError(f"{example}: {why}")
    cases = _cases(ocp, full_information)
    summary: dict[str, Any] = {"example": example, "x0": x0, "cases": {}}
    claims: list[Claim] = []
    with staged_directory(out_dir) as stage:  # the reports and the summary, whole or nothing
        _optimality_cases(stage, problem.source, ocp, cases, policies, x0, quick, summary, claims)
        write_study(stage, {}, summary, claims)
    return summary


def _optimality_cases(
    stage: Path,
    source: str,
    ocp: Any,
    cases: dict[str, Any],
    policies: Any,
    x0: NDArray[np.float64],
    quick: bool,
    summary: dict[str, Any],
    claims: list[Claim],
) -> None:
    """One optimality report per case of bases, into ``stage/<case>``."""
    # Long on purpose: one policy iteration, its comparison, report and claims per case share
    # the settings and the summary they fill in.
    from optcoord.io.optimality_report import closed_loop, write_report
    from optcoord.jobs.optimality import compare_iterates
    from optcoord.optimal.collocation import CollocationSettings
    from optcoord.optimal.lq_oracles import linear_network
    from optcoord.optimal.pi_settings import PISettings
    from optcoord.optimal.policy_iteration import policy_iteration

    settings = PISettings(
        samples=60 if quick else 200, max_iterations=12 if quick else 40, epsilon=1e-14
    )
    colloc = CollocationSettings(horizon=20 if quick else 30, intervals=100 if quick else 300)
    lq = linear_network(ocp)
    figure = {"report_mpi_ring.toml": "6-9", "report_mpi_nonlinear.toml": "10-13"}.get(
        summary["example"], ""
    )
    for name, bases in cases.items():
        result = policy_iteration(ocp, bases, policies, settings=settings)
        iterates = [rec.theta for rec in result.history]
        numbers = list(range(1, len(iterates) + 1))
        if quick and len(iterates) > 3:  # the first and the last two, labelled as they are
            iterates, numbers = iterates[:1] + iterates[-2:], numbers[:1] + numbers[-2:]
        comparison = compare_iterates(
            ocp, bases, iterates, [x0], collocation=colloc, lq=lq, iterations=numbers
        )
        loop = closed_loop(ocp, result, x0)
        data = write_report(stage / name, source, result, comparison, loop)
        final = data["iterations"][-1]["agents"]
        # the claim is judged over 20 s (the figures show the first 5): the nonlinear agents
        # approach consensus with a time constant of about 2.3 s
        settle = closed_loop(ocp, result, x0, horizon=20.0, points=2)
        states = settle["x"].reshape(2, ocp.n_agents, ocp.n_states)
        spread = float(np.ptp(states[-1], axis=0).max())
        spread0 = float(np.ptp(states[0], axis=0).max())
        change = result.history[-1].change if result.history else float("inf")
        if name == "report":  # the report's own bases: what Sec. 5.1.3 shows
            claims += _pi_claims(figure, (spread0, spread), float(settle["t"][-1]), result)
        summary["cases"][name] = {
            "status": result.status,
            "iterations": result.iterations,
            "final_gaps": [a["gap"] for a in final],
            "final_claimed": [a["claimed"] for a in final],
            "final_actual": [a["actual"] for a in final],
            "final_best_response": [a["best_response"] for a in final],
            "nash_gap_holds": comparison.nash_gap.holds,
            "monotone": comparison.monotone.holds,
            "last_change": change,
            "closed_loop_spread": [spread0, spread],
        }


def _pi_claims(
    figure: str, spreads: tuple[float, float], horizon: float, result: Any
) -> list[Claim]:
    """Sec. 5.1.3's statements about policy iteration with the report's single-node bases."""
    spread0, spread = spreads
    change = result.history[-1].change if result.history else float("inf")
    return [
        Claim(
            "the agents reach consensus under the learned policy",
            f"report Sec. 5.1.3, Figure {figure.split('-')[0]}",
            spread < 1e-2 * spread0,
            f"spread {spread0:.3g} -> {spread:.3g} at t = {horizon:g} s",
        ),
        Claim(
            "the weights of the single-node approximators converge",
            f"report Sec. 5.1.3, Figure {figure.split('-')[-1]}",
            change <= 1e-8,
            f"last change of the weights {change:.3g} after {result.iterations} "
            f"iterations (status {result.status})",
            note=(
                f"status {result.status}: the run stopped at its budget of "
                f"{result.iterations} iterations before the weights' change fell to the "
                "stopping rule's 1e-14; the claim is that they converge, judged on the change "
                "(at most 1e-8), not on that status"
                if result.status == "max_iterations"
                else ""
            ),
        ),
    ]


def _cases(ocp: Any, full_information: bool) -> dict[str, list[Any]]:
    """The bases compared: the report's, a neighbourhood polynomial, full information."""
    from optcoord.optimal.bases import make_basis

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
    return cases
