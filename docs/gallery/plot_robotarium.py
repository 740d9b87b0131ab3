"""
Take a verified design to the Robotarium
========================================

The Robotarium is a public testbed of small unicycle robots; an experiment is one ``main.py``
that runs unchanged in its simulator (``rps``) and on the real robots.  ``optcoord robotarium``
writes that file from a formation or coverage problem file: the design placed in the arena,
its law and numbers inline, the robots' barrier certificates and unicycle mapping.  Here both
shipped designs run in the Robotarium's simulator, as ``--simulate`` runs them, and
:mod:`verify` checks the robots: kept apart, no iteration over the actuator limits, and the end
against optcoord's own simulation of the same design (docs/robotarium.md).
"""

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Rectangle

from optcoord.io.examples import example_path
from optcoord.io.problem_applications import load_coverage, load_formation
from optcoord.robotarium import arena
from optcoord.robotarium.experiment import experiment, simulate

# %%
# A hexagon of six robots on a directed ring (the sign law with Theorem 1 gains), and eight
# robots covering an L-shaped room (the gradient law).  The generated script is short.
runs = {
    "formation": simulate(experiment(load_formation(example_path("formation_hexagon.toml")))),
    "coverage": simulate(experiment(load_coverage(example_path("coverage_l_shape.toml")))),
}
for name, run in runs.items():
    print(f"{name}: main.py of {run.main.count(chr(10))} lines, scale {run.design.placement.scale}")
    for verdict in run.verdicts.values():
        print("  ", "HOLDS" if verdict.holds else "VIOLATED", verdict.message)
    assert run.holds

# %%
# The robots' paths in the simulator and their final frame (dots), in the arena.
fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
x0, x1, y0, y1 = arena.ARENA
for ax, (name, run) in zip(axes, runs.items(), strict=True):
    q = run.poses["poses"]
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False))
    if name == "coverage":
        region = np.asarray(run.design.data["REGION"])
        ax.fill(region[:, 0], region[:, 1], alpha=0.12)
    for i in range(q.shape[1]):
        ax.plot(q[:, i, 0], q[:, i, 1], linewidth=0.8)
    ax.plot(q[0, :, 0], q[0, :, 1], "k^", markersize=4)
    ax.plot(q[-1, :, 0], q[-1, :, 1], "ko", markersize=5)
    ax.set_aspect("equal")
    ax.set_title(f"{name}: the last frame at t = {run.poses['t'][-1]:.1f} s", fontsize=9)
fig.tight_layout()
plt.show()
