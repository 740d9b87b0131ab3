"""Report Example 1 (Sec. 4.2.1, Figures 1-2): sign consensus under sequence (5).

Three agents, dwell 0.1 s, x(0) = (0.01, -0.01, 0.1) (the report's values; the paper has
(0, 0, 0.1)).  With the standard gains (11) the spread stays bounded away from zero forever
(Figure 1); with Theorem 1 gains it goes to zero (Figure 2).

    python -m studies.example1 --out out/example1 [--quick]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from optcoord.io.examples import example_path
from optcoord.io.problem_file import load_problem
from optcoord.jobs.registry import JOBS
from studies._common import Claim, consensus_time, save_study, spread_figure

_EXAMPLE = load_problem(example_path("report_sequence_5.toml"))  # the shipped problem file
SEQUENCE_5 = [m.toarray().astype(int).tolist() for m in _EXAMPLE.network.sparse_matrices()]
"""The report's sequence (5), as the shipped example gives it."""
X0 = tuple(float(v) for v in np.ravel(np.asarray(_EXAMPLE.initial)))
"""The example's initial states, (0.01, -0.01, 0.1)."""


def run(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """Simulate both designs; write fig1_standard.png, fig2_theorem1.png and summary.json."""
    horizon = 15.0 if quick else 30.0
    runs: dict[str, Any] = {}
    summary: dict[str, Any] = {"horizon": horizon, "x0": X0, "dwell": 0.1, "runs": {}}
    job = JOBS["synth_gains"]  # the user's path: the shipped problem file through its job
    for objective in ("standard", "balanced", "report"):
        options = {"theorem": 1, "objective": objective, "horizon": horizon}
        run = job.run(job.prepare(_EXAMPLE, options)).result
        traj, gains, lyap = run.trajectory, run.gain_conditions, run.lyapunov
        late = traj.spread[traj.t >= horizon / 2, 0]
        runs[objective] = traj
        summary["runs"][objective] = {
            "spread_end": float(traj.spread[-1, 0]),
            "spread_min_second_half": float(late.min()),
            "final_state": traj.x[-1, :, 0],
            "events": traj.events,
            "consensus_time_1pct": consensus_time(traj),
            "gain_conditions_hold": gains.holds,
            "run_consistent": run.consistency.holds,
            "lyapunov_holds": lyap.holds,
            "lyapunov_message": lyap.message,
        }
    figures = {
        "fig1_standard": spread_figure(
            {"standard gains (11)": runs["standard"]},
            title="Example 1, standard gains (11): no consensus",
        ),
        "fig2_theorem1": spread_figure(
            {
                "Theorem 1 gains, balanced": runs["balanced"],
                "Theorem 1 gains, report's choice (12)": runs["report"],
            },
            title="Example 1, Theorem 1 gains: consensus",
        ),
    }
    claims = _claims(summary, horizon)
    save_study(out_dir, figures, summary, claims)
    return summary


def _claims(summary: dict[str, Any], horizon: float) -> list[Claim]:
    """What the report states, and whether this run reproduces it."""
    spread0 = float(np.ptp(X0))
    standard, balanced, choice = (summary["runs"][k] for k in ("standard", "balanced", "report"))
    return [
        Claim(
            "with the standard gain (11) the agents do not reach consensus",
            "report Sec. 4.2.1, Example 1, Figure 1",
            standard["spread_min_second_half"] > 0.05 * spread0 and not standard["lyapunov_holds"],
            f"spread stays at {standard['spread_min_second_half']:.3g} (initial {spread0:.3g}); "
            f"contraction: {standard['lyapunov_holds']}",
            note=(
                "a failure to reach consensus is what the report shows here: the standard "
                "gains ignore Theorem 1's bounds, and Example 1 is their counterexample"
            ),
        ),
        Claim(
            "Theorem 1 gains reach consensus under the same sequence",
            "report Sec. 4.2.2, Figure 2",
            all(
                r["spread_end"] < 1e-3 * spread0
                and r["gain_conditions_hold"]
                and r["lyapunov_holds"]
                for r in (balanced, choice)
            ),
            f"spread at t = {horizon:g} s: {balanced['spread_end']:.3g} (balanced), "
            f"{choice['spread_end']:.3g} (the report's choice (12)); conditions and contraction "
            "checked",
        ),
    ]
