"""
Cover a region with robots, with and without a communication range
===================================================================

Voronoi coverage (report Sec. 6.2): each robot drives an off-centre point of its unicycle
towards the centroid of its Voronoi cell, which lowers the coverage cost (73) when every robot
knows every other.  With a limited communication range a robot computes its cell from the
robots within range alone.  Eight robots start in one part of a pentagon of your own; the
independent checkers of :mod:`verify.coverage` recompute the cells, the costs and the centroids
from the positions.
"""

import os

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon

from optcoord.apps.coverage import deploy_gradient
from optcoord.apps.coverage_geometry import ConvexPolygon, voronoi_cells
from verify.coverage import check_centroidal, check_cost_nonincreasing

QUICK = os.environ.get("OPTCOORD_DOCS_QUICK") == "1"
steps = 250 if QUICK else 3000
region = ConvexPolygon([[0, 0], [4, 0], [5, 2.5], [2, 4.5], [-0.5, 2.5]])
rng = np.random.default_rng(2)
n = 8
poses = np.column_stack(
    [0.5 + 2.0 * rng.random(n), 0.4 + 1.5 * rng.random(n), rng.uniform(-np.pi, np.pi, n)]
)

# %%
# Full communication: the cost, recomputed by the checker from the positions, never rises.
full = deploy_gradient(region, poses, gain=2.0, sample_time=0.05, max_steps=steps)
cost = check_cost_nonincreasing(full.t, full.points, region.vertices, claimed=full.cost)
print(full.status, f"cost {full.cost[0]:.3f} -> {full.cost[-1]:.4f};", cost.message)
assert cost.holds
if full.status == "converged":
    print(check_centroidal(full.points[-1], region.vertices).message)

# %%
# A communication range of 1.5: each robot computes its cell from the robots within range
# alone, so robots that do not hear each other may claim overlapping cells until they come
# closer.
limited = deploy_gradient(
    region, poses, gain=2.0, sample_time=0.05, max_steps=steps, comm_range=1.5
)
print(limited.status, f"cost {limited.cost[0]:.3f} -> {limited.cost[-1]:.4f}")

fig, axes = plt.subplots(1, 3, figsize=(11, 3.8))
panels = ((full, 0, np.inf, "start"), (full, -1, np.inf, "full communication"),
          (limited, -1, 1.5, "range 1.5"))  # fmt: skip
for ax, (run, k, reach, label) in zip(axes, panels, strict=True):
    for cell in voronoi_cells(run.points[k], region, comm_range=reach):
        ax.add_patch(Polygon(cell, fill=False, lw=0.8))
    ax.add_patch(Polygon(region.vertices, fill=False, lw=1.5, color="black"))
    if k == -1:
        for i in range(n):
            ax.plot(*run.points[:, i].T, lw=0.6, color="0.6")
    ax.plot(*run.points[k].T, "o", ms=4)
    ax.set_aspect("equal")
    ax.set_xlim(-0.7, 5.2)
    ax.set_ylim(-0.2, 4.7)
    ax.set_title(f"{label} (step {run.t.size - 1 if k == -1 else 0})", fontsize=9)
fig.tight_layout()
