"""
Drive unicycles into a formation on a switching network
=======================================================

The sign formation law (report Sec. 6.1, (57)-(58)) turns the sign consensus of Theorem 1
into formation control: each unicycle steers an off-centre point so that its error to its
place in the shape, in a frame moving along a desired path, agrees with its neighbours'.
Six robots here, on a network of your own that switches between two sensing matrices, change
from a hexagon to a line while the frame moves at 0.05 m/s.  The shape is checked in the
script itself: at the end of each segment every robot's point, less the frame's origin and
its place in the shape, must be the same for all (the law leaves a common translation free).
"""

import os

import matplotlib.pyplot as plt
import numpy as np

from optcoord.apps.formation import MovingFrame, sign_formation
from optcoord.model.network import SwitchingSequence

QUICK = os.environ.get("OPTCOORD_DOCS_QUICK") == "1"
hold = 8.0 if QUICK else 20.0
n = 6
ring = np.eye(n, dtype=int) + np.roll(np.eye(n, dtype=int), 1, axis=1)  # i hears i+1
chords = np.eye(n, dtype=int)
chords[[0, 2, 4], [3, 5, 1]] = 1
seq = SwitchingSequence([ring, chords], 0.1, periodic=True)

angle = 2 * np.pi * np.arange(n) / n
hexagon = 0.6 * np.column_stack([np.cos(angle), np.sin(angle)])
line = np.column_stack([np.linspace(-1.0, 1.0, n), np.zeros(n)])
frame = MovingFrame(q0=lambda t: [0.05 * t, 0.0], q0_dot=lambda t: [0.05, 0.0])
rng = np.random.default_rng(4)
z0 = rng.uniform(-1.5, 1.5, (n, 2))
run = sign_formation(
    seq, frame, [(0.0, hexagon), (hold, line)], z0, rng.uniform(-np.pi, np.pi, n),
    horizon=2 * hold, samples=60,
)  # fmt: skip
print(run.status, run.message)

# %%
# The check, from the sampled points alone: the spread of ``z_i - q_0 - a_i`` over the robots.
for end, shape, name in ((hold, hexagon, "hexagon"), (2 * hold, line, "line")):
    k = np.searchsorted(run.t, end - 1e-9) - 1
    rest = run.z[k] - np.array(frame.q0(run.t[k])) - shape
    spread = np.linalg.norm(rest - rest.mean(axis=0), axis=1).max()
    print(f"{name} at t = {run.t[k]:.2f}: largest deviation from the shape {spread:.2e} m")
    assert spread < 1e-6

fig, ax = plt.subplots(figsize=(7.5, 4))
for i in range(n):
    ax.plot(run.z[:, i, 0], run.z[:, i, 1], lw=0.9)
for end in (hold, 2 * hold):
    k = np.searchsorted(run.t, end - 1e-9) - 1
    ax.plot(run.z[k, :, 0], run.z[k, :, 1], "ko", ms=4)
ax.plot(*z0.T, "x", color="0.4", ms=5)
ax.set_aspect("equal")
ax.set_title("six unicycles: hexagon, then line, in a frame moving at 0.05 m/s", fontsize=10)
fig.tight_layout()
