"""Report Sec. 6.1.3, Figure 26: four robots under the ring S of 6.1.3 with the sign formation
law (57)-(58) and Theorem 1 gains, changing shape rectangle -> line -> rhombus -> point.

The desired trajectory is q_0(t) = (0.05 t, 0) m (the report gives no numbers; the experiment
paper quotes 100 mm/s), gains chosen at every 0.1 s (c_upper = 0.1 s), off-centre distance
R = 0.1 m; each shape is held 15 s.  The formation error (largest deviation from the shape,
up to the common translation the law leaves free) is measured at the end of every shape.

    python -m studies formation_shapes --out out/formation_shapes [--quick]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from optcoord.apps.formation import MovingFrame, sign_formation
from optcoord.model.network import SwitchingSequence
from studies._common import Claim, save_study

S = [[1, 1, 0, 0], [0, 1, 1, 0], [0, 0, 1, 1], [1, 0, 0, 1]]
SHAPES = {
    "rectangle": [[0.6, 0.4], [-0.6, 0.4], [-0.6, -0.4], [0.6, -0.4]],
    "line": [[0.9, 0.0], [0.3, 0.0], [-0.3, 0.0], [-0.9, 0.0]],
    "rhombus": [[0.6, 0.0], [0.0, 0.4], [-0.6, 0.0], [0.0, -0.4]],
    "point": [[0.0, 0.0]] * 4,
}


def run(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """Simulate the four shapes; figure and summary.json."""
    hold = 6.0 if quick else 15.0
    seq = SwitchingSequence([S], 0.1, periodic=True)
    frame = MovingFrame(q0=lambda t: [0.05 * t, 0.0], q0_dot=lambda t: [0.05, 0.0])
    schedule = [(k * hold, np.array(a)) for k, a in enumerate(SHAPES.values())]
    z0 = np.array([[0.3, 0.9], [-1.1, 0.2], [0.2, -1.0], [1.2, -0.3]])
    result = sign_formation(
        seq,
        frame,
        schedule,
        z0,
        np.array([0.0, 1.0, 2.0, -1.0]),
        horizon=hold * len(SHAPES),
        samples=100,
    )
    err = result.formation_error
    at_end = {}
    for k, name in enumerate(SHAPES):
        end = (k + 1) * hold
        at_end[name] = float(err[np.searchsorted(result.t, end - 1e-9) - 1])
    summary: dict[str, Any] = {
        "status": result.status,
        "hold_s": hold,
        "formation_error_at_end": at_end,
        "formation_error_initial": float(err[0]),
    }
    fig = Figure(figsize=(8, 6))
    ax_path, ax_err = fig.subplots(2, 1)
    for i in range(4):
        ax_path.plot(result.z[:, i, 0], result.z[:, i, 1], linewidth=0.9, label=f"robot {i}")
    for k in range(len(SHAPES)):
        idx = np.searchsorted(result.t, (k + 1) * hold - 1e-9) - 1
        ax_path.plot(result.z[idx, :, 0], result.z[idx, :, 1], "ko", markersize=3)
    ax_path.set_aspect("equal")
    ax_path.legend(fontsize=7)
    ax_path.set_title("off-centre points; dots: the shape at the end of each phase", fontsize=9)
    ax_err.semilogy(result.t, np.maximum(err, 1e-16))
    ax_err.set_xlabel("t (s)")
    ax_err.set_ylabel("formation error (m)")
    fig.tight_layout()
    claims = [
        Claim(
            "the formation changes from rectangle to line to rhombus and converges to one point",
            "experimental-validation paper, Figure 11; report Sec. 6.1.3",
            result.status == "completed" and max(at_end.values()) < 1e-6,
            "formation error at the end of each phase: "
            + ", ".join(f"{k} {v:.2g}" for k, v in at_end.items()),
        )
    ]
    save_study(out_dir, {"formation_sign": fig}, summary, claims)
    return summary
