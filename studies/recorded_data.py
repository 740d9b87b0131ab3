"""How much data learning needs: off-policy learning from records (Jiang & Jiang,
Automatica 2012).

One unstable agent x' = A x + B u (A = [[0, 1], [1, -1]], B = (0, 1)), pinned to a leader at
the origin, Q = I, R = 1, recorded by ``optcoord record``'s own recorder (probing amplitude
0.5, policy u = -3 p - 2 v) for records of increasing length, then corrupted by Gaussian
measurement noise on the states (standard deviation sigma), and learned off-policy with
Simpson's rule on intervals of 50 samples (0.1 s; longer intervals carry the value's change
above the noise).  The error is the largest relative error of the learned value weights against
python-control's ``care``.  The figure is the error against the number of samples, one line
per noise level; a user reads off how long a record their noise level needs.

    python -m studies recorded_data --out out/recorded_data [--quick]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import control
import numpy as np
from matplotlib.figure import Figure

from optcoord.io.examples import example_path
from optcoord.io.problem_file import load_problem
from optcoord.jobs.registry import JOBS
from optcoord.model.records import Record
from optcoord.optimal.bases import make_basis
from optcoord.optimal.from_data.off_policy import OffPolicySettings, off_policy_iteration
from optcoord.optimal.network_ocp import NetworkOCP
from studies._common import Claim, save_study

A = np.array([[0.0, 1.0], [1.0, -1.0]])
B = np.array([[0.0], [1.0]])
EXAMPLE = "unstable_agent.toml"
DT = 0.002


def _learn(record: Record, ocp: NetworkOCP) -> tuple[str, np.ndarray]:
    basis = make_basis("quadratic", 0, [], 2, pinned=1.0)
    settings = OffPolicySettings(quadrature="simpson", max_iterations=40, samples_per_interval=50)

    def start(states: np.ndarray) -> np.ndarray:
        return np.asarray(-(3.0 * states[:, [0]] + 2.0 * states[:, [1]]))

    result = off_policy_iteration(record, ocp, [basis], [start], settings)
    return result.status, result.theta[0]


def _figure(rows: list[dict[str, Any]], sigmas: list[float]) -> Figure:
    """Error against samples, one line per noise level."""
    fig = Figure(figsize=(6.5, 4.0))
    ax = fig.subplots()
    for sigma in sigmas:
        mine = [r for r in rows if r["sigma"] == sigma]
        ax.loglog(
            [r["samples"] for r in mine],
            [max(r["relative_error"], 1e-16) for r in mine],
            marker="o",
            label=f"sigma = {sigma:g}" if sigma else "noise-free",
        )
    ax.set_xlabel("samples in the record (dt = 2 ms)")
    ax.set_ylabel("relative error of the learned value")
    ax.set_title("off-policy learning from a record vs care", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def run(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """Writes recorded_data.png and summary.json."""
    problem = load_problem(example_path(EXAMPLE))
    horizons = [1.0, 4.0] if quick else [1.0, 2.0, 4.0, 8.0, 16.0]
    sigmas = [0.0, 1e-3] if quick else [0.0, 1e-4, 1e-3, 1e-2]
    p = control.care(A, B, np.eye(2), np.eye(1))[0]
    truth = np.array([p[0, 0], 2 * p[0, 1], p[1, 1]])
    ocp = NetworkOCP.from_problem(problem)
    rng = np.random.default_rng(0)
    rows = []
    for horizon in horizons:
        recorder = JOBS["record"]
        options = {"horizon": horizon, "dt": DT, "noise": 0.5, "seed": 1}
        clean = recorder.run(recorder.prepare(problem, options)).result
        for sigma in sigmas:
            noisy = Record.from_arrays(
                clean.t, clean.x + sigma * rng.standard_normal(clean.x.shape), clean.u
            )
            status, theta = _learn(noisy, ocp)
            error = float(np.abs(theta - truth).max() / np.abs(truth).max())
            rows.append(
                {
                    "horizon": horizon,
                    "samples": int(clean.t.size),
                    "sigma": sigma,
                    "status": status,
                    "relative_error": error,
                    "theta": theta.tolist(),
                }
            )
    fig = _figure(rows, sigmas)
    summary: dict[str, Any] = {
        "parameters": {
            "A": A.tolist(),
            "B": B.tolist(),
            "dt": DT,
            "probing": 0.5,
            "samples_per_interval": 50,
        },
        "riccati_weights": truth.tolist(),
        "runs": rows,
    }
    clean_rows = [r for r in rows if r["sigma"] == 0.0]
    worst = max(r["relative_error"] for r in clean_rows)
    claims = [
        Claim(
            "from noise-free data under any exploring input, model-free policy iteration "
            "converges to the optimal (Riccati) value",
            "Jiang & Jiang, Automatica 2012, Theorem 7",
            all(r["status"] == "converged" for r in clean_rows) and worst < 1e-6,
            f"noise-free records of {clean_rows[0]['samples']}-{clean_rows[-1]['samples']} "
            f"samples: all converged, largest relative error {worst:.2g}",
        )
    ]
    save_study(out_dir, {"recorded_data": fig}, summary, claims)
    return summary
