"""Benchmark: Theorem 1 gain synthesis over many switching instants.

200 agents, 1000 switching instants (``--quick``: 60 agents, 100 instants).  Three ways to get
the same ``balanced`` gains at every instant:

* the closed form (the default path),
* the DPP path: one parametrised cvxpy problem, re-solved by Clarabel,
* the named baseline: a new cvxpy problem built (and canonicalised) at every instant.

Prints seconds per instant and the ratios against the baseline; checks that all three agree.

    python benchmarks/gains.py [--quick]
"""

from __future__ import annotations

import argparse
import time

import cvxpy as cp
import numpy as np

from optcoord.consensus.gains import GainSettings, GainSynthesizer
from optcoord.model.network import SwitchingSequence


def rebuild_each_time(synth: GainSynthesizer, k: int, x: np.ndarray) -> np.ndarray:
    """Baseline: the balanced LP written from scratch with constants, then solved."""
    ref = synth.synthesize(k, 0.0, x)  # bounds/budgets only (cheap); the LP is rebuilt below
    links = synth.links_at(k)
    rows, cols = np.nonzero(links)
    n = links.shape[0]
    a = cp.Variable(rows.size)
    t = cp.Variable(n)
    cons = [a >= 0, a <= ref.budget[rows]]
    incidence = np.zeros((n, rows.size))
    incidence[rows, np.arange(rows.size)] = 1.0
    cons += [incidence @ a <= ref.budget, t[rows] <= a]
    has = links.any(axis=1)
    cons += [t[~has] == 0] if (~has).any() else []
    cp.Problem(cp.Maximize(cp.sum(t)), cons).solve(solver=cp.CLARABEL)
    alpha = np.zeros((n, n))
    alpha[rows, cols] = a.value
    return alpha


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    n, instants = (60, 100) if args.quick else (200, 1000)
    rng = np.random.default_rng(0)
    mats = []
    for _ in range(10):
        m = (rng.random((n, n)) < 0.03).astype(int)
        np.fill_diagonal(m, 1)
        mats.append(m)
    seq = SwitchingSequence(mats, 0.1, periodic=True)
    states = rng.normal(size=(instants, n))
    closed = GainSynthesizer(seq)
    dpp = GainSynthesizer(seq, settings=GainSettings(method="lp"))

    def run(fn) -> tuple[float, list[np.ndarray]]:  # type: ignore[no-untyped-def]
        start = time.perf_counter()
        out = [fn(k, states[k]) for k in range(instants)]
        return time.perf_counter() - start, out

    t_closed, a_closed = run(lambda k, x: closed.synthesize(k, 0.0, x).alpha)
    t_dpp, a_dpp = run(lambda k, x: dpp.synthesize(k, 0.0, x).alpha)
    t_base, a_base = run(lambda k, x: rebuild_each_time(closed, k, x))

    # the balanced optimum is the smallest gain per agent; compare it across the three paths
    def minimum(alpha: np.ndarray, k: int) -> np.ndarray:
        links = closed.links_at(k)
        return np.array([alpha[l, links[l]].min() if links[l].any() else 0.0 for l in range(n)])

    gap = max(
        max(np.abs(minimum(a, k) - minimum(a_closed[k], k)).max() for k, a in enumerate(other))
        for other in (a_dpp, a_base)
    )
    print(
        f"{n} agents, {instants} switching instants, "
        f"~{int(np.mean([m.sum() - n for m in mats]))} links per matrix"
    )
    print(f"closed form:             {1e3 * t_closed / instants:8.3f} ms/instant")
    print(f"DPP (built once):        {1e3 * t_dpp / instants:8.3f} ms/instant")
    print(f"rebuild every instant:   {1e3 * t_base / instants:8.3f} ms/instant  (baseline)")
    print(f"ratio baseline / DPP:         {t_base / t_dpp:.1f}x")
    print(f"ratio baseline / closed form: {t_base / t_closed:.1f}x")
    print(f"largest difference of the balanced optimum between paths: {gap:.2e}")


if __name__ == "__main__":
    main()
