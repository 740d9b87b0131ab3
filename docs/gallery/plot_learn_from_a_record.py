"""
Learn an optimal policy from recorded data
==========================================

Your agent is x' = A x + B u, but you do not know A and B: you have a record of its states
and inputs while it was driven by some stabilising controller plus an exploring signal.
Off-policy policy iteration (:func:`~optcoord.optimal.from_data.off_policy.off_policy_iteration`,
the data-driven side of Algorithm 1) learns the optimal value and policy from the record alone.
Here the record is simulated with scipy (as your data logger would give it), written to CSV
and read back with the same checks as any user's file, and the learned value is compared
with python-control's Riccati solution, which the learner never sees.
"""

import os
import tempfile
from pathlib import Path

import control
import matplotlib.pyplot as plt
import numpy as np
from scipy.integrate import solve_ivp

from optcoord.io.examples import example_path
from optcoord.io.problem_file import load_problem
from optcoord.io.records import read_record, write_record
from optcoord.model.records import Record
from optcoord.optimal.bases import make_basis
from optcoord.optimal.from_data.off_policy import OffPolicySettings, off_policy_iteration
from optcoord.optimal.network_ocp import NetworkOCP

QUICK = os.environ.get("OPTCOORD_DOCS_QUICK") == "1"
A = np.array([[0.0, 1.0], [1.0, -1.0]])  # unstable; unknown to the learner
B = np.array([[0.0], [1.0]])

# %%
# The record: the agent under u = -3 p - 2 v plus a sum of sinusoids (the exploration), sampled
# every 2 ms.  Shapes are (T, N, n): one agent with states (p, v) and one input.
dt, horizon = 0.002, 2.0 if QUICK else 6.0
t = np.arange(0.0, horizon + dt / 2, dt)
freqs = np.array([1.3, 2.9, 4.1, 7.7, 11.3])


def u_of(time, x):
    return -(3.0 * x[0] + 2.0 * x[1]) + 0.5 * np.sin(np.outer(np.atleast_1d(time), freqs)).sum(-1)


sol = solve_ivp(
    lambda time, x: A @ x + B[:, 0] * u_of(time, x)[0],
    (0.0, horizon),
    [1.0, -1.0],
    t_eval=t,
    rtol=1e-11,
    atol=1e-12,
)
x = sol.y.T
u = np.array([u_of(ti, xi)[0] for ti, xi in zip(t, x, strict=True)])
with tempfile.TemporaryDirectory() as folder:
    path = Path(folder) / "agent.csv"
    write_record(path, Record.from_arrays(t, x[:, None, :], u[:, None, None]))
    record = read_record(path)  # validated: shapes, finite numbers, increasing times
print(f"{path.name}: {record.t.size} samples")

# %%
# What the learner is told: the cost (Q = I, R = 1), the agent's state and input names, and
# a stabilising start policy.  The problem's f and g are there for the schema; off-policy
# learning reads only the record.
problem = load_problem(example_path("unstable_agent.toml"))  # shipped with optcoord
ocp = NetworkOCP.from_problem(problem)
basis = make_basis("quadratic", 0, [], 2, pinned=1.0)  # V = w1 p^2 + w2 p v + w3 v^2
result = off_policy_iteration(
    record,
    ocp,
    [basis],
    [lambda s: -(3.0 * s[:, [0]] + 2.0 * s[:, [1]])],
    OffPolicySettings(quadrature="simpson", samples_per_interval=50, max_iterations=40),
)
print(result.status, result.message)

# %%
# The independent answer: the Riccati equation of (A, B, Q, R), solved by python-control.
p = control.care(A, B, np.eye(2), np.eye(1))[0]
truth = np.array([p[0, 0], 2 * p[0, 1], p[1, 1]])
learned = result.theta[0]
error = np.abs(learned - truth).max() / np.abs(truth).max()
print("learned", np.round(learned, 6), "Riccati", np.round(truth, 6), f"error {error:.1e}")
assert result.success and error < 1e-5

fig, (left, right) = plt.subplots(1, 2, figsize=(8, 3.3))
left.semilogy([h["change"] for h in result.history], marker="o")
left.set_xlabel("iteration")
left.set_ylabel("change of the weights")
width = 0.38
names = ["p^2", "p v", "v^2"]
right.bar(np.arange(3) - width / 2, truth, width, label="Riccati (care)")
right.bar(np.arange(3) + width / 2, learned, width, label="learned from the record")
right.set_xticks(range(3), names)
right.legend(fontsize=8)
right.set_title(f"relative error {error:.1e}", fontsize=10)
fig.tight_layout()
