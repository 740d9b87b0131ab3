"""The job behind ``optcoord coverage``: deploy a ``[coverage]`` file's robots, check, write.

* ``gradient``: the sampled gradient law (77) on the off-centre points
  (:func:`optcoord.apps.coverage.deploy_gradient`).  Verdicts (by :mod:`verify.coverage`, its
  own cells and integrals): the cost (73) never rises and agrees with the cost the deployment
  reported, and the final configuration is centroidal within ``tolerance``.
* ``chained``: the consensus-based centroid control in chained form
  (:func:`optcoord.apps.coverage.deploy_chained`).  It claims no monotone cost: the verdict is
  the centroidal configuration (which it need not reach: the robots agree on their offsets
  from their centroids, and the offsets need not vanish).

With a limited sensing range the law descends the limited-range cost J_r towards the
centroids of the sensed cells, which the checker does not compute: that run has no verdict
but its own status, and ``lines`` says so.  The centroidal tolerance defaults to 1e-4 of the
region's diameter.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from optcoord.apps.coverage import (
    ChainedDeploymentResult,
    DeploymentResult,
    deploy_chained,
    deploy_gradient,
)
from optcoord.apps.coverage_geometry import Density, Polygon, voronoi_cells
from optcoord.errors import SpecError
from optcoord.jobs.contract import Outcome, following, reached_bar
from optcoord.model.applications import CoverageProblem
from verify.coverage import check_centroidal, check_cost_nonincreasing
from verify.verdict import Verdict

__all__ = ["CoverageJob", "CoveragePlan", "coverage_points", "density_of", "prepare_coverage"]


@dataclass(frozen=True)
class CoveragePlan:
    """What :func:`prepare_coverage` validated."""

    problem: CoverageProblem
    region: Polygon
    tolerance: float


def prepare_coverage(problem: CoverageProblem, *, tolerance: float | None = None) -> CoveragePlan:
    """Check the options before any work.

    Raises
    ------
    SpecError
        Naming the flag.
    """
    region = Polygon(problem.region)
    diameter = float(np.ptp(region.vertices, axis=0).max())
    tol = 1e-4 * diameter if tolerance is None else tolerance
    if not (math.isfinite(tol) and tol > 0):
        raise SpecError("command line", "--tolerance", f"expected a number > 0, got {tol}")
    return CoveragePlan(problem, region, tol)


def density_of(problem: CoverageProblem) -> Density | None:
    """phi(x, y) of the file, vectorised (None: uniform)."""
    if problem.density is None:
        return None
    import sympy

    x, y = sympy.symbols("x y", real=True)
    fn = sympy.lambdify((x, y), problem.density.to_sympy({"x": x, "y": y}), modules="numpy")

    def phi(px: np.ndarray, py: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.asarray(fn(px, py), dtype=np.float64), np.shape(px))

    return phi


def coverage_points(run: DeploymentResult | ChainedDeploymentResult) -> np.ndarray:
    """(K+1, N, 2): the points whose cells the law uses (off-centre points, or positions for
    the chained law)."""
    if isinstance(run, DeploymentResult):
        return np.asarray(run.points)
    return np.asarray(run.poses[:, :, :2])


def _deploy(plan: CoveragePlan, bar: Any) -> DeploymentResult | ChainedDeploymentResult:
    p = plan.problem
    common: dict[str, Any] = {
        "progress": reached_bar(bar),
        "sample_time": p.sample_time,
        "max_steps": p.max_steps,
        "epsilon": p.epsilon,
        "comm_range": p.comm_range,
        "density": density_of(p),
    }
    if p.law == "gradient":
        law: dict[str, Any] = {"offset": p.offset, "gain": p.gain, "sensing_range": p.sensing_range}
        return deploy_gradient(plan.region, p.initial, **law, **common)
    return deploy_chained(plan.region, p.initial, a2=p.a2, **common)


def _verdicts(
    plan: CoveragePlan, run: DeploymentResult | ChainedDeploymentResult
) -> dict[str, Verdict]:
    p = plan.problem
    if np.isfinite(p.sensing_range) or run.t.size == 0:
        return {}
    points = coverage_points(run)
    density = None if p.density is None else str(p.density)
    region = plan.region.vertices
    out = {
        "centroidal": check_centroidal(
            points[-1], region, comm_range=p.comm_range, tolerance=plan.tolerance, density=density
        )
    }
    if p.law == "gradient":
        out["cost"] = check_cost_nonincreasing(
            run.t, points, region, comm_range=p.comm_range, claimed=run.cost, density=density
        )
    return out


class CoverageJob:
    """``coverage``: option ``tolerance`` (:func:`prepare_coverage`); ``holds`` when the
    deployment converged and every verdict holds.  ``write`` gives coverage.json,
    coverage.png and poses.npz (a record of the poses, as ``formation``)."""

    name = "coverage"
    writes = True

    def prepare(self, problem: CoverageProblem, options: Mapping[str, Any]) -> CoveragePlan:
        return prepare_coverage(problem, tolerance=options.get("tolerance"))

    def run(self, plan: CoveragePlan, *, show_progress: bool = False) -> Outcome:
        with following(show_progress, "deploying", "step", total=plan.problem.max_steps) as bar:
            run = _deploy(plan, bar)
        verdicts = _verdicts(plan, run)
        holds = bool(run.success and all(v.holds for v in verdicts.values()))
        facts = {"plan": plan}
        return Outcome.of(self.name, run, holds=holds, verdicts=verdicts, facts=facts)

    def write(self, outcome: Outcome, directory: str | Path) -> str:
        from optcoord.io.application_runs import write_application_run

        run = outcome.result
        write_application_run(
            directory,
            "coverage",
            self.summary(outcome),
            run.t,
            run.poses,
            plot_coverage(outcome.facts["plan"], run),
        )
        return f"wrote {directory}/coverage.json, coverage.png, poses.npz"

    def summary(self, outcome: Outcome) -> dict[str, Any]:
        run, plan = outcome.result, outcome.facts["plan"]
        centroidal = outcome.verdicts.get("centroidal")
        return {
            "status": outcome.status,
            "holds": outcome.holds,
            "message": outcome.message,
            "law": plan.problem.law,
            "reached": bool(centroidal is not None and centroidal.holds),  # the campaign row's
            "spread_final": _distance(centroidal),  # columns
            "steps": int(run.t.size - 1),
            "cost_initial": float(run.cost[0]) if run.cost.size else math.nan,
            "cost_final": float(run.cost[-1]) if run.cost.size else math.nan,
            "verdicts": {k: v.to_dict() for k, v in outcome.verdicts.items()},
        }

    def lines(self, outcome: Outcome, *, as_json: bool = False) -> list[str]:
        plan, run = outcome.facts["plan"], outcome.result
        out = [f"{plan.problem.law} law: {outcome.status}: {outcome.message}"]
        if run.cost.size:
            out.append(f"coverage cost {run.cost[0]:.6g} -> {run.cost[-1]:.6g}")
        for v in outcome.verdicts.values():
            out.append(("HOLDS: " if v.holds else "VIOLATED: ") + v.message)
        if not outcome.verdicts:
            out.append(
                "NOT CHECKED: with a sensing range the law descends J_r, whose sensed "
                "centroids the checker does not compute"
            )
        return out


def plot_coverage(plan: CoveragePlan, run: DeploymentResult | ChainedDeploymentResult) -> Figure:
    """The region, the robots' paths, the final cells and centroids; the cost per step."""
    p = plan.problem
    points = coverage_points(run)
    fig = Figure(figsize=(8, 8))
    ax, ax_cost = fig.subplots(2, 1, gridspec_kw={"height_ratios": [2.2, 1]})
    outline = np.vstack([plan.region.vertices, plan.region.vertices[:1]])
    ax.plot(outline[:, 0], outline[:, 1], color="black", linewidth=1.2)
    if points.shape[0]:
        for cell in voronoi_cells(points[-1], plan.region, comm_range=p.comm_range):
            if len(cell) >= 3:
                ring = np.vstack([cell, cell[:1]])
                ax.fill(ring[:, 0], ring[:, 1], alpha=0.15)
        for i in range(points.shape[1]):
            ax.plot(points[:, i, 0], points[:, i, 1], linewidth=0.8)
        ax.plot(points[-1, :, 0], points[-1, :, 1], "ko", markersize=4)
        ax.plot(points[0, :, 0], points[0, :, 1], "k^", markersize=4)
    if run.centroids.shape[0]:
        ax.plot(run.centroids[-1, :, 0], run.centroids[-1, :, 1], "x", color="tab:red")
    ax.set_aspect("equal")
    ax.set_title(
        f"{p.law} law: start (triangles), end (dots), centroids (crosses), final cells",
        fontsize=9,
    )
    ax_cost.plot(run.t, run.cost, color="black")
    ax_cost.set_xlabel("t (s)")
    ax_cost.set_ylabel("coverage cost")
    fig.tight_layout()
    return fig


def _distance(verdict: Verdict | None) -> float:
    """The largest distance to a centroid a centroidal verdict measured (NaN: none)."""
    if verdict is None:
        return math.nan
    if verdict.holds:
        return float((verdict.witness or {})["largest_distance"])
    found = (verdict.counterexample or {}).get("distance")
    return math.nan if found is None else float(found)
