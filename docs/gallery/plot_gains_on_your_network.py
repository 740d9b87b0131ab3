"""
Synthesise and verify Theorem 1/2 gains on your own network
===========================================================

Sign consensus ``u_l = sum_j alpha_lj sgn(x_j - x_l)`` reaches consensus on a switching
network when the gains satisfy the conditions of Theorem 1 (no delays, (13)-(15)) or
Theorem 2 (delays, (17)-(19)) at every switching instant.  Here the network is yours: eight
agents, four random sensing matrices switching every 0.1 s, and a delay on each link of up to
0.05 s.  :class:`~optcoord.consensus.gains.GainSynthesizer` chooses the gains at each instant,
:func:`~optcoord.consensus.simulation.simulate_event_driven` simulates the closed loop exactly,
and the independent checkers of :mod:`verify` re-compute the conditions from the numbers.
"""

import os

import matplotlib.pyplot as plt
import numpy as np

import optcoord
from verify.completeness import check_sequence
from verify.gain_conditions import check_gain_conditions
from verify.lyapunov import check_sign_consensus_lyapunov

QUICK = os.environ.get("OPTCOORD_DOCS_QUICK") == "1"
horizon = 4.0 if QUICK else 20.0
rng = np.random.default_rng(3)
n = 8

# %%
# The network: four random matrices, redrawn until the sequence is sequentially complete
# (Theorem 2 needs it), and a random delay on each link.
while True:
    matrices = []
    for _ in range(4):
        s = (rng.random((n, n)) < 0.25).astype(int)
        np.fill_diagonal(s, 1)
        matrices.append(s)
    if check_sequence(matrices, periodic=True).holds:
        break
delay = rng.uniform(0.0, 0.05, (n, n))
np.fill_diagonal(delay, 0.0)
seq = optcoord.SwitchingSequence(matrices, 0.1, periodic=True, delay=delay)
x0 = rng.normal(size=n)

# %%
# Theorem 2 gains, chosen at every switching instant from what each agent has received, and
# the exact hybrid simulation (agents slide along each other once they meet).
synth = optcoord.GainSynthesizer(seq, theorem=2)
traj = optcoord.simulate_event_driven(seq, x0, synth, horizon=horizon)
print(traj.status, traj.message)
print(f"spread {traj.spread[0, 0]:.3f} -> {traj.spread[-1, 0]:.2e}")

# %%
# The checkers take plain arrays and trust nothing of the synthesis: the conditions (17)-(19)
# at every instant and agent, and the Lyapunov function's decrease.
used = [matrices[k] for k in traj.matrix_index]
conditions = check_gain_conditions(
    traj.t,
    traj.x,
    traj.switch_times,
    used,
    traj.alpha,
    dwell_upper=seq.dwell_upper,
    delay=delay,
    theorem=2,
)
lyapunov = check_sign_consensus_lyapunov(
    traj.t, traj.x, traj.switch_times, used, delay_bound=seq.delay_bound
)
print(conditions.holds, conditions.message)
print(lyapunov.holds, lyapunov.message)
assert traj.success and conditions.holds and lyapunov.holds

# %%
# The trajectories: piecewise linear between events, each switching instant a dotted line.
fig, ax = plt.subplots(figsize=(7, 3.8))
ax.plot(traj.t, traj.x[:, :, 0], lw=1.2)
for t_k in traj.switch_times[:: max(1, len(traj.switch_times) // 20)]:
    ax.axvline(t_k, color="0.85", lw=0.6, ls=":", zorder=0)
ax.set_xlabel("t (s)")
ax.set_ylabel("x_l")
ax.set_title(f"{n} agents, Theorem 2 gains, delays up to 0.05 s ({traj.events} events)")
fig.tight_layout()
