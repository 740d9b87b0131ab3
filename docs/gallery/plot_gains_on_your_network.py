"""
Synthesise and verify Theorem 1/2 gains on your own network
===========================================================

Sign consensus ``u_l = sum_j alpha_lj sgn(x_j - x_l)`` reaches consensus on a switching
network when the gains satisfy the conditions of Theorem 1 (no delays, (13)-(15)) or
Theorem 2 (delays, (17)-(19)) at every switching instant.  Here the network is yours: eight
agents and four random sensing matrices switching every 0.1 s, first as they are, then with a
delay on each link of up to 0.05 s.  :class:`~optcoord.consensus.gains.GainSynthesizer`
chooses the gains at each instant, :func:`~optcoord.consensus.simulation.simulate_event_driven`
simulates the closed loop exactly, and the independent checkers of :mod:`verify` re-compute
the conditions from the numbers.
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
# (both theorems need it), and a random delay on each link.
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
x0 = rng.normal(size=n)

# %%
# Each theorem on the network it is for: Theorem 1 without the delays, Theorem 2 with them.
# The gains are chosen at every switching instant from what each agent has received, and the
# hybrid simulation is exact (agents slide along each other once they meet).
networks = {
    1: optcoord.SwitchingSequence(matrices, 0.1, periodic=True),
    2: optcoord.SwitchingSequence(matrices, 0.1, periodic=True, delay=delay),
}
runs = {}
for theorem, seq in networks.items():
    synth = optcoord.GainSynthesizer(seq, theorem=theorem)
    traj = optcoord.simulate_event_driven(seq, x0, synth, horizon=horizon)
    print(f"Theorem {theorem}: {traj.message}; spread {traj.spread[0, 0]:.3f} -> "
          f"{traj.spread[-1, 0]:.2e}")  # fmt: skip

    # The checkers take plain arrays and trust nothing of the synthesis: the conditions
    # (13)-(15) or (17)-(19) at every instant and agent, and the Lyapunov function's decrease.
    used = [matrices[k] for k in traj.matrix_index]
    conditions = check_gain_conditions(
        traj.t,
        traj.x,
        traj.switch_times,
        used,
        traj.alpha,
        dwell_upper=seq.dwell_upper,
        delay=seq.delay_given,
        theorem=theorem,
    )
    lyapunov = check_sign_consensus_lyapunov(
        traj.t, traj.x, traj.switch_times, used, delay_bound=seq.delay_bound
    )
    print("  ", conditions.message)
    print("  ", lyapunov.message)
    assert traj.success and conditions.holds and lyapunov.holds
    runs[theorem] = traj

# %%
# The trajectories: piecewise linear between events.
fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
for ax, (theorem, traj) in zip(axes, runs.items(), strict=True):
    ax.plot(traj.t, traj.x[:, :, 0], lw=1.1)
    ax.set_xlabel("t (s)")
    label = "no delays" if theorem == 1 else "delays up to 0.05 s"
    ax.set_title(f"Theorem {theorem} gains, {label} ({traj.events} events)", fontsize=10)
axes[0].set_ylabel("x_l")
fig.tight_layout()
