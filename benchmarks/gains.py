"""Benchmark: Theorem 1 gain synthesis at a switching instant, against named references.

Part 1, the closed form (the default ``balanced`` path) at 200 and 10,000 agents, ~6 links per
agent, 10 matrices: ``GainSynthesizer.synthesize_links`` (ties, cases, bounds, budgets,
allocation, the result) per instant against the **named reference**: a plain vectorised numpy
computation of the Theorem 1 bounds alone on the same CSR links (two ``reduceat``, three
``where``), written here.  Target: within 3x.

Part 2, the LP path at 200 agents: the DPP problem built once per matrix and re-solved by
Clarabel, against the **named baseline** of a new cvxpy problem built (and canonicalised) at
every instant.  Clarabel's own solve time (``solver_stats.solve_time``) is printed as the floor
no re-use of the model can go below.  All paths must agree on the balanced optimum.

    python benchmarks/gains.py [--quick]      # --quick: 60 and 2,000 agents, fewer instants
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from optcoord.consensus.gains import GainSettings, GainSynthesizer
from optcoord.model.network import SwitchingSequence

DEGREE = 6  # links per agent, on average (and one more each, so that none has none)


def network(n: int, seed: int) -> tuple[SwitchingSequence, list[sp.csr_array]]:
    rng = np.random.default_rng(seed)
    mats = []
    for _ in range(10):
        rows, cols = rng.integers(0, n, DEGREE * n), rng.integers(0, n, DEGREE * n)
        rows = np.concatenate([rows, np.arange(n)])  # every agent has a neighbour
        cols = np.concatenate([cols, rng.permutation(n)])
        keep = rows != cols
        m = sp.csr_array((np.ones(keep.sum()), (rows[keep], cols[keep])), shape=(n, n))
        m = (m + sp.eye_array(n, format="csr")).tocsr()
        m.data[:] = 1.0
        mats.append(m)
    return SwitchingSequence(mats, 0.1, periodic=True), mats


def reference_bounds(x: np.ndarray, indptr: np.ndarray, cols: np.ndarray, dwell: float):  # type: ignore[no-untyped-def]
    """The bounds of Theorem 1 (13)-(15) on links in CSR order, plainly (every agent has a
    link): B_l = (x_l - min) / c if x_l >= max, (max - x_l) / c if x_l <= min, else the
    smaller distance over c; inf when all are equal."""
    seen = x[cols]
    high = np.maximum.reduceat(seen, indptr[:-1])
    low = np.minimum.reduceat(seen, indptr[:-1])
    up, down = high - x, x - low
    top, bottom = x >= high, x <= low
    bound = np.where(
        top, np.where(bottom, np.inf, down), np.where(bottom, up, np.minimum(up, down))
    )
    return bound / dwell


def per_instant(fn: Callable[[int], object], instants: int, repeats: int = 3) -> float:
    """The best of ``repeats`` passes over all instants, in seconds per instant."""
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        for k in range(instants):
            fn(k)
        best = min(best, time.perf_counter() - start)
    return best / instants


def closed_form_part(n: int, instants: int) -> float:
    seq, mats = network(n, seed=n)
    states = np.random.default_rng(1).normal(size=(instants, n))
    synth = GainSynthesizer(seq)
    pattern = []
    for m in mats:
        off = (m - sp.diags_array(m.diagonal())).tocsr()
        off.eliminate_zeros()
        off.sort_indices()
        pattern.append((off.indptr, off.indices))
    for k in range(instants):  # the same bounds, or the benchmark is void
        indptr, cols = pattern[k % 10]
        got = synth.synthesize_links(k, 0.0, states[k]).bound
        want = reference_bounds(states[k], indptr, cols, seq.dwell_upper)
        np.testing.assert_allclose(got, want, rtol=1e-14)
    t_ours = per_instant(lambda k: synth.synthesize_links(k, 0.0, states[k]), instants)
    t_ref = per_instant(
        lambda k: reference_bounds(states[k], *pattern[k % 10], seq.dwell_upper), instants
    )
    print(
        f"{n:>6} agents, {int(np.mean([m.nnz for m in mats])) - n} links: "
        f"closed form {1e6 * t_ours:9.1f} us/instant, numpy bounds reference "
        f"{1e6 * t_ref:8.1f} us; ratio {t_ours / t_ref:.2f}x (target <= 3)"
    )
    return t_ours / t_ref


def rebuild_each_time(synth: GainSynthesizer, k: int, x: np.ndarray) -> np.ndarray:
    """Baseline: the balanced LP written from scratch with constants, then solved."""
    ref = synth.synthesize_links(k, 0.0, x)  # bounds/budgets only (cheap); the LP is rebuilt
    links = synth.links_at(k)
    rows, cols = np.nonzero(links)
    n = links.shape[0]
    a = cp.Variable(rows.size)
    t = cp.Variable(n)
    incidence = sp.csr_array(
        (np.ones(rows.size), (rows, np.arange(rows.size))), shape=(n, rows.size)
    )
    cons = [a >= 0, a <= ref.budget[rows], incidence @ a <= ref.budget, t[rows] <= a]
    has = links.any(axis=1)
    cons += [t[~has] == 0] if (~has).any() else []
    cp.Problem(cp.Maximize(cp.sum(t)), cons).solve(solver=cp.CLARABEL)
    alpha = np.zeros((n, n))
    alpha[rows, cols] = a.value
    return alpha


def lp_part(n: int, instants: int) -> None:
    seq, _ = network(n, seed=n)
    states = np.random.default_rng(1).normal(size=(instants, n))
    closed = GainSynthesizer(seq)
    dpp = GainSynthesizer(seq, settings=GainSettings(method="lp"))
    solver_time = 0.0

    def dpp_solve(k: int) -> np.ndarray:
        nonlocal solver_time
        alpha = dpp.synthesize(k, 0.0, states[k]).alpha
        solver_time += dpp._lps[seq.index_at_instant(k)].problem.solver_stats.solve_time or 0.0
        return alpha

    a_dpp = [dpp_solve(k) for k in range(instants)]  # builds the 10 problems
    solver_time = 0.0
    start = time.perf_counter()
    a_dpp = [dpp_solve(k) for k in range(instants)]
    t_dpp = (time.perf_counter() - start) / instants
    floor = solver_time / instants
    start = time.perf_counter()
    a_base = [rebuild_each_time(closed, k, states[k]) for k in range(instants)]
    t_base = (time.perf_counter() - start) / instants
    a_closed = [closed.synthesize(k, 0.0, states[k]).alpha for k in range(instants)]

    def smallest(alpha: np.ndarray, k: int) -> np.ndarray:
        links = closed.links_at(k)
        return np.array([alpha[l, links[l]].min() if links[l].any() else 0.0 for l in range(n)])

    gap = max(
        np.abs(smallest(a[k], k) - smallest(a_closed[k], k)).max()
        for a in (a_dpp, a_base)
        for k in range(instants)
    )
    print(f"LP path, {n} agents, {instants} instants:")
    print(f"  DPP (built once):       {1e3 * t_dpp:7.3f} ms/instant")
    print(f"  rebuild every instant:  {1e3 * t_base:7.3f} ms/instant  (baseline)")
    print(f"  Clarabel's solve alone: {1e3 * floor:7.3f} ms/instant  (the floor of any re-use)")
    print(
        f"  ratio baseline / DPP {t_base / t_dpp:.1f}x; the most any re-use could reach is "
        f"baseline / floor = {t_base / floor:.1f}x"
    )
    print(f"  largest difference of the balanced optimum between the paths: {gap:.2e}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    sizes, instants = ((60, 2000), 200) if args.quick else ((200, 10_000), 1000)
    print(f"Theorem 1 balanced gains, ~{DEGREE} links per agent, 10 matrices")
    for n in sizes:
        closed_form_part(n, instants if n < 5000 else instants // 5)
    lp_part(sizes[0], 50 if args.quick else 200)


if __name__ == "__main__":
    main()
