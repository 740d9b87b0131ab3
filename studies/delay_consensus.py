"""Theorem 2 (report Sec. 4.2.2, (16)-(19)): sign consensus with transmission delays.

Report Example 1's sequence (5) with every link delayed by tau, for a delay shorter than the
dwell (tau = 0.05 s < c_upper = 0.1 s) and a longer one (tau = 0.3 s, so max(c_upper, r) = r),
with the standard gains (11) and with Theorem 2 gains; and a random five-agent network with
per-link delays.  Each run is checked by the independent verifiers.

    python -m studies delay_consensus --out out/delay_consensus [--quick]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from optcoord.io.problem_file import problem_from_dict
from optcoord.jobs.registry import JOBS
from studies._common import Claim, save_study, spread_figure
from studies.example1 import SEQUENCE_5, X0
from verify.completeness import check_sequence


def _random_network(seed: int) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    while True:
        mats = []
        for _ in range(4):
            m = (rng.random((5, 5)) < 0.35).astype(int)
            np.fill_diagonal(m, 1)
            mats.append(m)
        if check_sequence(mats, periodic=True).holds:
            break
    tau = rng.uniform(0.0, 0.2, (5, 5))
    np.fill_diagonal(tau, 0.0)
    return mats, tau, rng.normal(size=5)


def _problem(matrices: Any, tau: Any, x0: Any) -> dict[str, Any]:
    """The problem file (as tables) of one case: the network, its delays, the agents."""
    delay = tau.tolist() if isinstance(tau, np.ndarray) else float(tau)
    initial = [[float(v)] for v in np.ravel(x0)]
    return {
        "network": {
            "matrices": [np.asarray(m).astype(int).tolist() for m in matrices],
            "dwell": 0.1,
            "periodic": True,
            "delay": delay,
        },
        "agents": [{"preset": "single_integrator", "count": len(initial), "initial": initial}],
    }


def run(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """Run every case; write one figure per network and summary.json."""
    horizon = 15.0 if quick else 30.0
    mats, tau_random, x_random = _random_network(7)
    networks: dict[str, tuple[Any, Any, Any]] = {
        "example1_tau0.05": (SEQUENCE_5, 0.05, X0),
        "example1_tau0.3": (SEQUENCE_5, 0.3, X0),
        "random5_tau_up_to_0.2": (mats, tau_random, x_random),
    }
    summary: dict[str, Any] = {"horizon": horizon, "cases": {}}
    figures = {}
    job = JOBS["synth_gains"]  # each network as a problem file, through its job
    for name, (matrices, tau, x0) in networks.items():
        problem = problem_from_dict(_problem(matrices, tau, x0), source=name)
        runs = {}
        for label, objective in (
            ("standard gains (11)", "standard"),
            ("Theorem 2 gains", "balanced"),
        ):
            options = {"theorem": 2, "objective": objective, "horizon": horizon}
            run = job.run(job.prepare(problem, options)).result
            traj, gains, lyap = run.trajectory, run.gain_conditions, run.lyapunov
            runs[label] = traj
            summary["cases"].setdefault(name, {})[label] = {
                "delay_bound": problem.network.delay_bound,
                "spread_initial": float(traj.spread[0, 0]),
                "spread_end": float(traj.spread[-1, 0]),
                "events": traj.events,
                "gain_conditions_hold": gains.holds,
                "run_consistent": run.consistency.holds,
                "lyapunov_holds": lyap.holds,
                "lyapunov_message": lyap.message,
            }
        figures[name] = spread_figure(runs, title=f"{name}: delayed sign consensus")
    theorem2 = {name: runs["Theorem 2 gains"] for name, runs in summary["cases"].items()}
    claims = [
        Claim(
            "with delays, Theorem 2 gains (17)-(19) reach consensus",
            "report Sec. 4.2.2, Theorem 2",
            all(
                r["spread_end"] < 1e-2 * r["spread_initial"]
                and r["gain_conditions_hold"]
                and r["lyapunov_holds"]
                for r in theorem2.values()
            ),
            "; ".join(
                f"{name}: {r['spread_initial']:.3g} -> {r['spread_end']:.3g}"
                for name, r in theorem2.items()
            ),
        )
    ]
    save_study(out_dir, figures, summary, claims)
    return summary
