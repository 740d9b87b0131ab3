"""Benchmark: model-based policy iteration on a 10-agent linear network against the LQ oracle.

Ten single integrators on a directed ring with chords, Q_ij = 1, R_i = 0.25; every agent's
value basis is quadratic in its differences to all agents (full information), so the PI fixed
point is the full-information Nash equilibrium.  The named baseline is that oracle: the coupled
Riccati equations solved by best responses (python-control ``care``,
optcoord.optimal.oracles.lq_oracles).  Prints iterations, times, their ratio, and the largest gain
difference.

    python benchmarks/pi.py [--agents 10]
"""

from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np

from optcoord.model.agents import preset
from optcoord.optimal.bases import make_basis
from optcoord.optimal.model_based.pi_settings import PISettings
from optcoord.optimal.model_based.policy_iteration import policy_iteration
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.oracles.lq_oracles import LQNetwork, nash_equilibrium
from optcoord.optimal.residuals import Residuals


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=10)
    args = parser.parse_args()
    n = args.agents
    s = np.eye(n, dtype=int)
    for i in range(n):
        s[i, (i + 1) % n] = 1
        s[i, (i + 3) % n] = 1
    links = s.astype(bool) & ~np.eye(n, dtype=bool)
    ocp = NetworkOCP.build([preset("single_integrator")] * n, links, r=0.25)
    bases = [make_basis("quadratic", i, [j for j in range(n) if j != i], 1) for i in range(n)]

    def initial(i: int):  # type: ignore[no-untyped-def]
        return lambda x: -(x[i] - x[(i + 1) % n]) - (x[i] - x[(i + 3) % n])

    start = time.perf_counter()
    result = policy_iteration(
        ocp,
        bases,
        [initial(i) for i in range(n)],
        settings=PISettings(samples=3 * bases[0].size, max_iterations=60, epsilon=1e-18),
    )
    t_pi = time.perf_counter() - start
    net = LQNetwork.build([[[0.0]]] * n, [[[1.0]]] * n, s, q=1.0, r=0.25)
    k0 = []
    for i in range(n):
        row = np.zeros((1, n))
        row[0, i] = 2.0
        row[0, (i + 1) % n] = row[0, (i + 3) % n] = -1.0
        k0.append(row)
    start = time.perf_counter()
    nash = nash_equilibrium(net, k0)
    t_oracle = time.perf_counter() - start
    res = Residuals(ocp, bases)
    gap = 0.0
    for i in range(n):
        u = res.minimizer(i)(res.x, result.theta[i])
        k = -np.asarray(ca.evalf(ca.jacobian(u, res.x))).reshape(1, n)
        gap = max(gap, float(np.abs(k - nash.gains[i]).max()))
    print(f"{n} agents, {bases[0].size} basis functions per agent")
    print(f"policy iteration: {result.status} in {result.iterations} iterations, {t_pi:.2f} s")
    print(f"coupled-Riccati oracle: {nash.status} in {nash.iterations} sweeps, {t_oracle:.3f} s")
    print(f"ratio PI / oracle: {t_pi / t_oracle:.1f}x")
    print(f"largest gain difference: {gap:.2e}")


if __name__ == "__main__":
    main()
