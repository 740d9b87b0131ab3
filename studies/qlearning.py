"""Report Sec. 5.2.3, Figures 14-17: cooperative Q-learning of three agents
x_i(k+1) = x_i(k) + T u_i(k), T = 0.05, on the ring S, Q_D = 10, R_D = 5, gamma = 0.98,
alpha = 0.5, x(0) = (0.5, 0.2, 0.3).

* the report's one-parameter Q-functions with the TD rule (41) (their minimiser moves the agents
  apart: the run reports how it diverges);
* full quadratic Q bases with the batch projection of 5.2.2 (Q-function policy iteration), and
  the closed loop of the learned policies;
* the DARE reference where one exists: one agent regulated to the origin (N = 1, leader at 0)
  with the same T, Q, R and gamma, whose learned Q-function is compared with the discounted
  DARE solution.

    python -m studies qlearning --out out/qlearning [--quick]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import control
import numpy as np
from matplotlib.figure import Figure

from optcoord.model.agents import preset
from optcoord.optimal.from_data.qlearning import make_q_basis, q_policy_iteration, td_q_learning
from optcoord.optimal.network_ocp import NetworkOCP
from studies._common import Claim, save_study

T, Q_D, R_D, GAMMA, ALPHA = 0.05, 10.0, 5.0, 0.98, 0.5
RING = np.array([[1, 1, 0], [0, 1, 1], [1, 0, 1]]).astype(bool) & ~np.eye(3, dtype=bool)
X0 = np.array([0.5, 0.2, 0.3])


def _ring() -> NetworkOCP:
    return NetworkOCP.build([preset("single_integrator")] * 3, RING, q=Q_D, r=R_D)


def _greedy_rollout(ocp: NetworkOCP, bases: Any, theta: Any, steps: int) -> np.ndarray:
    _, xs, _ = td_q_learning(
        ocp, bases, X0, step=T, steps=steps, gamma=GAMMA, alpha=0.0, initial=theta
    )
    return xs


def run(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """Writes figures and summary.json."""
    steps = 200 if quick else 1000
    ring = _ring()
    report_bases = [make_q_basis("report", ring, i) for i in range(3)]
    td, xs_td, _ = td_q_learning(
        ring, report_bases, X0, step=T, steps=steps, gamma=GAMMA, alpha=ALPHA
    )
    quad = [make_q_basis("quadratic", ring, i) for i in range(3)]
    start = [np.array([Q_D, -2 * Q_D * T, R_D + Q_D * T * T])] * 3  # greedy u = K (x_j - x_i)
    batch = q_policy_iteration(ring, quad, start, step=T, gamma=GAMMA, samples=60 if quick else 200)
    xs_batch = _greedy_rollout(ring, quad, batch.theta, steps)
    # DARE reference: one agent regulated to 0, x+ = x + T u, cost Q_D x^2 + R_D u^2
    single = NetworkOCP.build([preset("single_integrator")], [[1]], q=Q_D, r=R_D, pinning=[1.0])
    one = [make_q_basis("quadratic", single, 0)]
    learned = q_policy_iteration(
        single, one, [np.array([Q_D, 0.0, R_D + 1.0])], step=T, gamma=GAMMA, samples=60
    )
    p, _, _ = control.dare(
        np.sqrt(GAMMA) * np.eye(1), np.sqrt(GAMMA) * T * np.eye(1), Q_D * np.eye(1), R_D * np.eye(1)
    )
    h = np.array(
        [
            [Q_D + GAMMA * p[0, 0], GAMMA * T * p[0, 0]],
            [GAMMA * T * p[0, 0], R_D + GAMMA * T * T * p[0, 0]],
        ]
    )
    reference = np.array([h[0, 0], 2 * h[0, 1], h[1, 1]])
    summary: dict[str, Any] = {
        "parameters": {"T": T, "Q_D": Q_D, "R_D": R_D, "gamma": GAMMA, "alpha": ALPHA},
        "report_q_td": {
            "status": td.status,
            "message": td.message,
            "spread_initial": float(np.ptp(xs_td[0])),
            "spread_last": float(np.ptp(xs_td[-1])),
        },
        "quadratic_q_batch": {
            "status": batch.status,
            "iterations": batch.iterations,
            "theta": [t.tolist() for t in batch.theta],
            "spread_after_rollout": float(np.ptp(xs_batch[-1])),
        },
        "dare_reference_single_agent": {
            "status": learned.status,
            "learned": learned.theta[0].tolist(),
            "dare": reference.tolist(),
            "relative_error": float(
                np.abs(learned.theta[0] - reference).max() / np.abs(reference).max()
            ),
        },
    }
    fig = Figure(figsize=(7, 5))
    ax_a, ax_b = fig.subplots(2, 1)
    ax_a.plot(np.arange(len(xs_td)) * T, xs_td)
    ax_a.set_title("report's one-parameter Q-functions, TD rule (41)", fontsize=9)
    ax_b.plot(np.arange(len(xs_batch)) * T, xs_batch)
    ax_b.set_title("quadratic Q-functions, batch projection (5.2.2)", fontsize=9)
    ax_b.set_xlabel("t (s)")
    fig.tight_layout()
    claims = _claims(summary)
    save_study(out_dir, {"qlearning": fig}, summary, claims)
    return summary


def _claims(summary: dict[str, Any]) -> list[Claim]:
    """What the report states, and whether this run reproduces it."""
    report_q = summary["report_q_td"]
    return [
        Claim(
            "cooperative Q-learning with the one-parameter Q-functions and the TD rule (41) "
            "reaches consensus (T = 0.05, Q_D = 10, R_D = 5, gamma = 0.98, alpha = 0.5)",
            "report Sec. 5.2.2, Figures 14-17",
            report_q["status"] == "completed"
            and report_q["spread_last"] < 0.1 * report_q["spread_initial"],
            f"{report_q['status']}: {report_q['message']}; spread {report_q['spread_initial']:.3g}"
            f" -> {report_q['spread_last']:.3g}",
            expected=False,
            why="the stated controls do not follow from the stated Q-function (a known defect "
            "listed with the report); the minimiser of the Q-function actually used is "
            "u_i = -(x_j - x_i)/2 whatever theta is, which moves the agents apart "
            "(docs/policy-iteration.md)",
        ),
    ]
