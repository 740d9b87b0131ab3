"""
Check a network's sequential completeness
=========================================

Is a switching network connected *enough* for the report's consensus theorems?  Sequential
completeness (Definitions 2-3) asks that the union of the sensing/communication matrices
over every window of consecutive switching intervals has a spanning tree.  This builds a
switching network of agents that each hear only nearby agents on a ring whose links change
over time, checks it with the independent verifier :func:`verify.completeness.check_sequence`,
and draws the witness: a spanning tree of each window's union, each link labelled with the
matrix that holds it.  Then one link is removed everywhere, and the verifier says which window
fails and why.
"""

import os

import matplotlib.pyplot as plt
import numpy as np

from verify.completeness import check_sequence

QUICK = os.environ.get("OPTCOORD_DOCS_QUICK") == "1"
n = 12 if QUICK else 40  # agents on a ring
rng = np.random.default_rng(1)

# %%
# A switching network: at each switching instant every agent hears its successor on the
# ring with probability 0.4 (and always itself).  Six matrices, one period.
matrices = []
for _ in range(6):
    s = np.eye(n, dtype=int)
    for i in range(n):
        if rng.random() < 0.4:
            s[i, (i + 1) % n] = 1  # S[i][j] = 1: agent i receives from agent j
    matrices.append(s)
# every link of the ring appears in at least one matrix of the period
for i in range(n):
    if not any(m[i, (i + 1) % n] for m in matrices):
        matrices[rng.integers(6)][i, (i + 1) % n] = 1

verdict = check_sequence(matrices, periodic=True)
print(verdict.holds, verdict.message)

# %%
# The witness of the window: a spanning tree of the union of the period, rooted at the
# root block, each link with the index of a matrix that holds it.  Anyone can re-check it
# against the matrices without trusting the verifier.
window = verdict.witness["windows"][0]
tree = np.asarray(window["tree"])  # one row per link: sender, receiver, matrix
angle = 2 * np.pi * np.arange(n) / n
pos = np.column_stack([np.cos(angle), np.sin(angle)])
fig, ax = plt.subplots(figsize=(5.5, 5.5))
colours = plt.get_cmap("tab10")
for sender, receiver, k in tree:
    a, b = pos[sender], pos[receiver]
    ax.annotate("", b, a, arrowprops={"arrowstyle": "->", "color": colours(k), "lw": 1.6})
ax.scatter(*pos.T, s=60, color="black", zorder=3)
for i, (x, y) in enumerate(pos):
    ax.text(1.12 * x, 1.12 * y, str(i), ha="center", va="center", fontsize=8)
ax.set_title(
    f"spanning tree of one period's union ({n} agents)\ncolour: the matrix holding the link"
)
ax.set_aspect("equal")
ax.axis("off")

# %%
# Remove two links of the ring from every matrix (agent 0 no longer hears 1, agent 5 no
# longer hears 6): the ring becomes two chains, each with its own root, and no agent reaches
# every other.  The verdict says so, and names the window that fails.
broken = [m.copy() for m in matrices]
for m in broken:
    m[0, 1] = m[5, 6] = 0
bad = check_sequence(broken, periodic=True)
print(bad.holds, bad.message)
assert verdict.holds and not bad.holds
