"""Benchmark: a best-response solve by direct collocation, and re-solves for new initial states.

The converse-HJB agent (known optimum V* = x1^2/2 + x2^2) over 25 s, 250 intervals, degree 3.
Named baseline: rebuilding the NLP (transcription + IPOPT set-up) for every initial state,
against the NLP built once and re-solved with the initial state as a parameter and a warm
start.  Prints the times and the ratio.

    python benchmarks/collocation.py [--solves 10]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.oracles.collocation import CollocationBestResponse, CollocationSettings

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from problems import converse_agent

MODEL = converse_agent()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solves", type=int, default=10)
    args = parser.parse_args()
    ocp = NetworkOCP.build([MODEL], [[1]], pinning=[1.0])
    x = ca.SX.sym("X", 2)
    policies = [ca.Function("u", [x], [0 * x[0]])]
    settings = CollocationSettings(horizon=25, intervals=250)
    states = np.random.default_rng(0).uniform(-0.8, 0.8, (args.solves, 2))
    start = time.perf_counter()
    once = CollocationBestResponse(ocp, 0, policies, settings=settings)
    build = time.perf_counter() - start
    first = once.solve(states[0])
    t_first = time.perf_counter() - start
    errors = []
    start = time.perf_counter()
    for x0 in states:
        r = once.solve(x0)
        errors.append(abs(r.cost - (0.5 * x0[0] ** 2 + x0[1] ** 2)))
    t_reuse = time.perf_counter() - start
    start = time.perf_counter()
    for x0 in states:
        CollocationBestResponse(ocp, 0, policies, settings=settings).solve(x0)
    t_rebuild = time.perf_counter() - start
    print(
        f"build {build:.2f} s; first solve {first.status} ({first.iterations} IPOPT iterations), "
        f"{t_first:.2f} s with the build"
    )
    print(
        f"{args.solves} re-solves, NLP built once, warm-started: {t_reuse / args.solves * 1e3:.1f}"
        " ms each"
    )
    print(
        f"{args.solves} solves, NLP rebuilt each time (baseline): "
        f"{t_rebuild / args.solves * 1e3:.1f} ms each"
    )
    print(f"ratio rebuilt / built once: {t_rebuild / t_reuse:.1f}x")
    print(f"largest |cost - V*(x0)|: {max(errors):.2e}")


if __name__ == "__main__":
    main()
