"""Report Sec. 5.3.3, Figures 18-23: adaptive consensus tracking (Theorem 4).

Agents x_1' = 2 x_1 + u_1, x_2' = x_2 + u_2, x_3' = 5 x_3 + u_3; the informed leader
x_0' = -x_0 + 2 cos t + 3 cos 2t; S = [[1,1,0],[1,1,1],[0,1,1]], B = diag(1, 0, 0); control (44)
with phi(t) = (cos t, cos 2t) and the adaptive laws with gain k = 5 (the report does not give
k; Gamma = 1/k; k = 1 also tracks, more slowly: error 0.93 over 50-60 s against 0.008 for
k = 5).  Initial states x(0) = (1, -1, 0.5), x_0(0) = 0, estimates 0 (not given in the
report either).  The tracking error is measured; V (48) is checked non-increasing.

    python -m studies adaptive_tracking --out out/adaptive_tracking [--quick]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from optcoord.apps.adaptive import AdaptiveTracking
from studies._common import Claim, save_study
from verify.lyapunov import (
    adaptive_lyapunov_identity,
    check_nonincreasing,
    check_theorem4_conditions,
)

S = [[1, 1, 0], [1, 1, 1], [0, 1, 1]]
B = [1.0, 0.0, 0.0]


def example() -> AdaptiveTracking:
    """The report's example."""
    return AdaptiveTracking.build(
        [2.0, 1.0, 5.0],
        S,
        B,
        a0=-1.0,
        w=[2.0, 3.0],
        phi=lambda t: [np.cos(t), np.cos(2 * t)],
        gain=5.0,
    )


def run(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """Simulate, check and plot (Figures 18-23)."""
    horizon = 40.0 if quick else 100.0
    design = example()
    run_ = design.simulate([1.0, -1.0, 0.5], 0.0, horizon=horizon, points=3001)
    err = run_.tracking_error
    last = run_.t >= horizon - 10.0
    summary: dict[str, Any] = {
        "horizon": horizon,
        "conditions": check_theorem4_conditions(S, B).to_dict(),
        "identity_N3": adaptive_lyapunov_identity(3).holds,
        "lyapunov_nonincreasing": check_nonincreasing(run_.t, run_.lyapunov).to_dict(),
        "max_tracking_error_last_10s": float(np.abs(err[last]).max()),
        "max_tracking_error_initial": float(np.abs(err[0]).max()),
        "final_a_hat": run_.a_hat[-1],
        "true_a_star": design.a0 - design.a,
        "final_w_hat": run_.w_hat[-1],
        "true_w": design.w,
    }
    fig = Figure(figsize=(7.5, 11))
    axes = fig.subplots(6, 1, sharex=True)
    axes[0].plot(run_.t, run_.leader)
    axes[0].set_ylabel("x_0 (Fig. 18)")
    axes[1].plot(run_.t, run_.x)
    axes[1].plot(run_.t, run_.leader, "k--", linewidth=0.8)
    axes[1].set_ylabel("x_i (Fig. 19)")
    axes[2].plot(run_.t, err)
    axes[2].set_ylabel("x_i - x_0 (Fig. 20)")
    axes[3].plot(run_.t, run_.u)
    axes[3].set_ylabel("u_i (Fig. 21)")
    axes[4].plot(run_.t, run_.a_hat)
    axes[4].set_ylabel("a^_i (Fig. 22)")
    axes[5].plot(run_.t, run_.w_hat.reshape(len(run_.t), -1))
    axes[5].set_ylabel("w^_ij (Fig. 23)")
    axes[5].set_xlabel("t (s)")
    fig.tight_layout()
    ratio = summary["max_tracking_error_last_10s"] / summary["max_tracking_error_initial"]
    claims = [
        Claim(
            "under Theorem 4's conditions every agent tracks the reference and V (52) never rises",
            "report Sec. 5.3, Theorem 4, Figures 18-23",
            summary["conditions"]["holds"]
            and summary["lyapunov_nonincreasing"]["holds"]
            and ratio < 0.1,
            f"conditions {summary['conditions']['holds']}; V non-increasing "
            f"{summary['lyapunov_nonincreasing']['holds']}; tracking error over the last 10 s "
            f"{ratio:.3g} of the initial",
        )
    ]
    save_study(out_dir, {"adaptive": fig}, summary, claims)
    return summary
