"""Report Sec. 6.2.3 / deployment paper Sec. IV, Figures 28-33: coverage of the 4 x 4 square
by the gradient law (77) through the off-centre point.

* five robots with full communication (Figures 28-30);
* the same five robots under the consensus-based centroid control (15)-(20) in chained form;
* ten robots with a limited communication range r_c, started in a chain so that their initial
  range topology contains the ring C(0) of the deployment paper (robot i hears i+1, robot 10
  hears robot 1) - the paper's C(0) is directed, a range rule is symmetric, so the initial
  topology here is the symmetric closure of C(0) (Figures 31-33).

Initial poses are not given in the report; they are stated in the summary.  The cost (73) is
checked non-increasing with full communication and the final configurations centroidal.

    python -m studies coverage_full --out out/coverage_full [--quick]
    python -m studies coverage_limited --out out/coverage_limited [--quick]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from optcoord.apps.coverage import deploy_chained, deploy_gradient
from optcoord.apps.coverage_geometry import ConvexPolygon, voronoi_cells
from optcoord.model.network import range_topology
from studies._common import Claim, save_study
from verify.coverage import check_centroidal, check_cost_nonincreasing

SQUARE = ConvexPolygon([[0, 0], [4, 0], [4, 4], [0, 4]])


def _figure(result: Any, title: str, comm_range: float) -> Figure:
    fig = Figure(figsize=(10, 3.4))
    axes = fig.subplots(1, 3)
    for ax, k, label in ((axes[0], 0, "initial"), (axes[1], -1, "final")):
        cells = voronoi_cells(result.points[k], SQUARE, comm_range=comm_range)
        for cell in cells:
            ax.add_patch(Polygon(cell, fill=False, linewidth=0.8))
        ax.plot(result.points[k][:, 0], result.points[k][:, 1], "o", markersize=4)
        ax.set_xlim(0, 4)
        ax.set_ylim(0, 4)
        ax.set_aspect("equal")
        ax.set_title(f"{label} positions and cells", fontsize=8)
    for i in range(result.points.shape[1]):
        axes[2].plot(result.points[:, i, 0], result.points[:, i, 1], linewidth=0.8)
    axes[2].set_xlim(0, 4)
    axes[2].set_ylim(0, 4)
    axes[2].set_aspect("equal")
    axes[2].set_title("evolution", fontsize=8)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def run(out_dir: str | Path, *, quick: bool = False, case: str = "full") -> dict[str, Any]:
    """One case (``full`` or ``limited``); figures and summary.json."""
    steps = 300 if quick else 3000
    if case == "full":
        return _full(out_dir, steps)
    if case == "limited":
        return _limited(out_dir, steps)
    raise ValueError(f"case: expected full or limited, got {case!r}")


FIVE = np.array(
    [[0.5, 0.5, 0.0], [1.0, 0.6, 1.0], [0.6, 1.2, 2.0], [1.3, 1.3, -1.0], [0.9, 0.3, 0.5]]
)


def _deployed(run: Any) -> dict[str, Any]:
    """A deployment's status, steps and coverage cost at its start and end."""
    return {
        "status": run.status,
        "steps": int(run.t.size - 1),
        "cost_initial": float(run.cost[0]),
        "cost_final": float(run.cost[-1]),
    }


def _full(out_dir: str | Path, steps: int) -> dict[str, Any]:
    full = deploy_gradient(SQUARE, FIVE, sample_time=0.05, gain=2.0, max_steps=steps)
    # the chained form needs |theta| < pi/2: robot 2's heading 2.0 is singular for it
    singular_start = deploy_chained(SQUARE, FIVE, sample_time=0.1, max_steps=steps)
    facing = FIVE.copy()
    facing[2, 2] = 0.3
    chained = deploy_chained(SQUARE, facing, sample_time=0.1, max_steps=steps)
    offsets = chained.poses[-1][:, :2] - chained.centroids[-1]
    summary: dict[str, Any] = {
        "five_full_communication": {
            "x0": FIVE,
            **_deployed(full),
            "cost_nonincreasing": check_cost_nonincreasing(
                full.t, full.points, SQUARE.vertices, claimed=full.cost
            ).to_dict(),
            "centroidal": check_centroidal(full.points[-1], SQUARE.vertices).to_dict(),
        },
        "five_consensus_based_chained": {
            **_deployed(chained),
            "final_offsets_from_centroids": offsets,
            "largest_distance_to_centroid": float(np.linalg.norm(offsets, axis=1).max()),
            "min_cos_theta": chained.min_cos_theta,
            "from_the_gradient_case_start": singular_start.message,
            "note": "(17)-(19) are consensus steps on x_i - C_i: the robots agree on a common "
            "offset from their centroids, which need not be zero",
        },
    }
    save_study(
        out_dir,
        {
            "five_full_communication": _figure(
                full, "5 robots, full communication (Figures 28-30)", np.inf
            )
        },
        summary,
        _claims_full(summary),
    )
    return summary


def _claims_full(summary: dict[str, Any]) -> list[Claim]:
    full, chained = summary["five_full_communication"], summary["five_consensus_based_chained"]
    return [
        Claim(
            "with full communication the gradient law lowers the coverage cost (73) and the "
            "robots reach a centroidal Voronoi configuration",
            "deployment paper, Sec. IV, Figures 28-30",
            full["cost_nonincreasing"]["holds"] and full["centroidal"]["holds"],
            f"{full['cost_nonincreasing']['message']}; {full['centroidal']['message']}",
        ),
        Claim(
            "the consensus-based centroid control (15)-(20) in chained form drives the robots "
            "to their centroids",
            "deployment paper, Sec. III.B, Algorithm 1",
            chained["largest_distance_to_centroid"] < 1e-3,
            f"largest distance to a centroid {chained['largest_distance_to_centroid']:.3g}",
            expected=False,
            why="(17)-(19) are consensus steps on x_i - C_i: they make the robots' offsets from "
            "their centroids agree, not vanish (docs/applications.md)",
        ),
    ]


def _limited(out_dir: str | Path, steps: int) -> dict[str, Any]:
    angles = np.linspace(0, 2 * np.pi, 11)[:-1]
    ring = np.column_stack([2 + 0.8 * np.cos(angles), 2 + 0.8 * np.sin(angles), angles])
    r_c = 0.7  # off-centre points on a circle of radius 0.9: neighbours 0.56 apart are in
    # range, the next ones (1.06) are not
    initial_topology = range_topology(
        ring[:, :2] + 0.1 * np.column_stack([np.cos(ring[:, 2]), np.sin(ring[:, 2])]), r_c
    ).to_dense()
    limited = deploy_gradient(
        SQUARE, ring, sample_time=0.05, gain=0.2, max_steps=steps, comm_range=r_c
    )
    summary: dict[str, Any] = {
        "ten_limited_range": {
            "x0": ring,
            "comm_range": r_c,
            "initial_topology": initial_topology,
            **_deployed(limited),
            "centroidal_with_local_cells": check_centroidal(
                limited.points[-1], SQUARE.vertices, comm_range=r_c
            ).to_dict(),
        },
    }
    save_study(
        out_dir,
        {"ten_limited_range": _figure(limited, f"10 robots, r_c = {r_c} (Figures 31-33)", r_c)},
        summary,
        [
            Claim(
                "ten robots with a limited communication range deploy over the region: from the "
                "ring C(0) they reach a configuration centroidal in the cells they compute",
                "deployment paper, Sec. IV, Figures 31-33",
                summary["ten_limited_range"]["centroidal_with_local_cells"]["holds"],
                f"{limited.status} after {limited.t.size - 1} steps; "
                + summary["ten_limited_range"]["centroidal_with_local_cells"]["message"],
                expected=False,
                why="optcoord's cells use the communication range only; the paper also limits "
                "sensing to a disc of radius r_s around each robot, which is not modelled yet. "
                "Without it a robot that loses its neighbours (r_c = 0.7 is shorter than the "
                "spacing of a spread configuration) sees all of Q and heads for its centre, so "
                "no spread centroidal configuration exists for this r_c",
            )
        ],
    )
    return summary


def run_full(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """The study ``coverage_full``: five robots, full communication (Figures 28-30)."""
    return run(out_dir, quick=quick, case="full")


def run_limited(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """The study ``coverage_limited``: ten robots, limited range from C(0) (Figures 31-33)."""
    return run(out_dir, quick=quick, case="limited")
