"""Benchmark: policy iteration and collocation against the number of agents N (3 to 50).

N single integrators on a directed ring with chords (agent i listens to i+1 and i+2), agent 0
pinned to a leader at the origin, Q_ij = 1, R_i = 0.25.

* **Policy iteration** (model-based, each agent's value quadratic in its own and its
  neighbours' differences): iterations per second over 6 iterations, the first (which composes
  the initial policies into the dynamics) included, and the set-up time.
* **Collocation**: agent 0's best response to the others' linear policies (horizon 10 s, 50
  intervals, degree 3): the NLP's build time, the solve, IPOPT's iterations per second, and the
  share of the solve spent in CasADi's function evaluations (the rest is IPOPT and its linear
  solver, MUMPS).

The growth is what this prints; there is no baseline to divide by (the policy-iteration
regressions are checked against composed policies in tests/test_policy_iteration.py).

    python benchmarks/scaling.py [--agents 3 5 10 20 35 50]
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
from optcoord.optimal.oracles.collocation import CollocationBestResponse, CollocationSettings


def network(n: int) -> tuple[NetworkOCP, list[list[int]]]:
    links = np.zeros((n, n), dtype=bool)
    for i in range(n):
        links[i, (i + 1) % n] = True
        if n > 3:
            links[i, (i + 2) % n] = True
    ocp = NetworkOCP.build(
        [preset("single_integrator")] * n, links, r=0.25, pinning=[1.0] + [0.0] * (n - 1)
    )
    return ocp, [[int(j) for j in np.flatnonzero(links[i])] for i in range(n)]


def consensus_policy(i: int, neighbours: list[int]):  # type: ignore[no-untyped-def]
    return lambda x: -sum(x[i] - x[j] for j in neighbours) - (x[i] if i == 0 else 0)


def pi_row(n: int) -> str:
    start = time.perf_counter()
    ocp, nb = network(n)
    bases = [
        make_basis("quadratic", i, nb[i], 1, pinned=1.0 if i == 0 else 0.0, leader=True)
        for i in range(n)
    ]
    setup = time.perf_counter() - start
    settings = PISettings(samples=3 * max(b.size for b in bases), max_iterations=6, epsilon=1e-300)
    start = time.perf_counter()
    result = policy_iteration(
        ocp, bases, [consensus_policy(i, nb[i]) for i in range(n)], settings=settings
    )
    run = time.perf_counter() - start
    return (
        f"PI   N={n:3d}: {result.iterations} iterations in {run:6.2f} s = "
        f"{result.iterations / run:7.2f} it/s (set-up {setup:.2f} s)"
    )


def collocation_row(n: int) -> str:
    ocp, nb = network(n)
    x = ca.SX.sym("X", ocp.state_size)
    policies = [ca.Function(f"u{i}", [x], [consensus_policy(i, nb[i])(x)]) for i in range(n)]
    start = time.perf_counter()
    best = CollocationBestResponse(
        ocp, 0, policies, settings=CollocationSettings(horizon=10, intervals=50)
    )
    build = time.perf_counter() - start
    start = time.perf_counter()
    result = best.solve(np.random.default_rng(n).uniform(-1, 1, ocp.state_size))
    solve = time.perf_counter() - start
    stats = best._solver.stats()
    evaluations = sum(v for k, v in stats.items() if k.startswith("t_wall_nlp"))
    return (
        f"COLL N={n:3d}: build {build:5.2f} s, {result.status} in {result.iterations} IPOPT "
        f"iterations, {solve:5.2f} s = {result.iterations / solve:6.1f} it/s "
        f"({100 * evaluations / solve:4.1f}% in function evaluations)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, nargs="+", default=[3, 5, 10, 20, 35, 50])
    args = parser.parse_args()
    for n in args.agents:
        print(pi_row(n), flush=True)
    for n in args.agents:
        print(collocation_row(n), flush=True)


if __name__ == "__main__":
    main()
