"""Report Sec. 6.1.5 / formation paper, Figure 27: Theorem 5 with distributed observers.

Three robots on q_0(t) = (sin 0.2t, -cos 0.2t) (heading th_0 = 0.2 t; the report's e_1 has a
sign typo), right-triangle offsets (0, 0), (-1, 1), (-1, -1), initial poses (0.1, 0.2, pi/4),
(1, -2, pi/6), (-1, -1.5, 0), T_s = 0.1 s, a_i2 = 0.2; robot 1 (index 0) is the only one that
sees q_0; the topology switches by the formation paper's sequence (8) (= report (7)).

What is measured and reported (not hidden): the observer errors, the formation error, whether
(12)-(13) hold at each instant (with (8) some robot has no neighbour at every instant, so (13)
fails), what the chained form does where the heading passes +-pi/2 (the plain form keeps
``|theta| < pi/2`` by construction; the re-based form, rotated by the estimated path direction,
meets the singularity unless the observers track closely), for the paper's equal observer
gains and for the tree gains of :func:`optcoord.apps.formation.observer_gains`, with margin
0.5 and a margin large enough to make up for the time robots spend disconnected.

    python -m studies formation_observers --out out/formation_observers [--quick]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from optcoord.apps.formation import chained_formation
from optcoord.model.network import SwitchingSequence
from studies._common import Claim, save_study
from verify.observers import check_observer_gains

SEQUENCE_8 = [
    [[1, 0, 0], [1, 1, 0], [0, 0, 1]],
    [[1, 1, 0], [0, 1, 0], [0, 0, 1]],
    [[1, 0, 0], [0, 1, 0], [1, 0, 1]],
    [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
]
ALPHA = [[0.0, 0.0], [-1.0, 1.0], [-1.0, -1.0]]
POSES = [[0.1, 0.2, np.pi / 4], [1.0, -2.0, np.pi / 6], [-1.0, -1.5, 0.0]]


def leader(t: float) -> list[float]:
    return [np.sin(0.2 * t), -np.cos(0.2 * t), 0.2 * t]


def run(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """Four variants (margin 0.5 / 4, plain / re-based chained form); figure, summary.json."""
    horizon = 20.0 if quick else 60.0
    seq = SwitchingSequence(SEQUENCE_8, 0.1, periodic=True)
    summary: dict[str, Any] = {"horizon": horizon, "variants": {}}
    runs = {}
    for mode, margin in (("equal", 0.5), ("tree", 0.5), ("tree", 4.0)):
        for rebase in (False, True):
            name = (
                f"{mode} gains, margin {margin:g}, {'re-based' if rebase else 'plain'} chained form"
            )
            r = chained_formation(
                seq,
                leader,
                0.2,
                [True, False, False],
                ALPHA,
                POSES,
                horizon=horizon,
                rebase=rebase,
                observer_margin=margin,
                observer_mode=mode,
            )
            late = r.t >= r.t[-1] - 10.0
            observers = check_observer_gains(
                r.observer_gains, r.leader_gains, r.sees_leader, r.leader_rates
            )
            runs[name] = r
            summary["variants"][name] = {
                "status": r.status,
                "message": r.message,
                "ran_until_s": float(r.t[-1]),
                "formation_error_end": float(r.formation_error[-1]),
                "observer_error_last_10s": float(r.observer_error[late].max()),
                "min_cos_theta": r.min_cos_theta,
                "observer_gains_12_13": observers.to_dict(),
                "instants_violating_12_13": (
                    observers.counterexample["instants_violating"]
                    if observers.counterexample
                    else 0
                ),
                "instants": len(r.observer_gains),
            }
    fig = Figure(figsize=(8, 6))
    ax_path, ax_err = fig.subplots(2, 1)
    best = runs["tree gains, margin 4, plain chained form"]
    for i in range(3):
        ax_path.plot(best.poses[:, i, 0], best.poses[:, i, 1], linewidth=0.8, label=f"robot {i}")
    ax_path.plot(best.leader[:, 0], best.leader[:, 1], "k--", linewidth=0.8, label="q_0")
    ax_path.set_aspect("equal")
    ax_path.legend(fontsize=7)
    ax_path.set_title("tree gains, margin 4, plain chained form (Figure 27)", fontsize=9)
    for name, r in runs.items():
        ax_err.plot(r.t, r.formation_error, label=name)
    ax_err.set_xlabel("t (s)")
    ax_err.set_ylabel("formation error")
    ax_err.legend(fontsize=6)
    fig.tight_layout()
    claims = _claims(summary)
    save_study(out_dir, {"formation_chained": fig}, summary, claims)
    return summary


def _claims(summary: dict[str, Any]) -> list[Claim]:
    """What the report states, and whether this run reproduces it."""
    tree = summary["variants"]["tree gains, margin 4, plain chained form"]
    return [
        Claim(
            "with distributed finite-time observers the robots estimate the leader and reach "
            "the formation (Theorem 5)",
            "report Sec. 6.1.4-6.1.5; formation paper, Theorem 1 and Figure 27",
            tree["observer_error_last_10s"] < 0.5 and tree["formation_error_end"] < 0.1,
            f"best variant (tree gains, margin 4): observer error over the last 10 s "
            f"{tree['observer_error_last_10s']:.3g}, formation error at the end "
            f"{tree['formation_error_end']:.3g}; (12)-(13) violated at "
            f"{tree['instants_violating_12_13']} of {tree['instants']} instants",
            expected=False,
            why="the observer conditions (12)-(13) need every robot to have a link at every "
            "instant; the report's sequence (8) leaves a robot without one at every instant, so "
            "Theorem 5's assumption fails and the observers lag by the time spent disconnected "
            "(the estimates stay within a neighbourhood, the formation error does not vanish)",
        )
    ]
