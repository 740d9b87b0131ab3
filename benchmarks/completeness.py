"""Benchmark: sequential completeness over a large sparse switching network.

Times ``verify.completeness.check_sequence`` (one pass per window over an incrementally kept
union; witnesses from the union's position bits) against two named baselines deciding the
same question on the same data:

* **csgraph loop**: for every window, the union summed afresh from its matrices, its strong
  components (``scipy.sparse.csgraph.connected_components``) and the count of source
  components - the plain per-window loop (target: optcoord at least 3x faster);
* **networkx**: the union as a DiGraph, ``nx.condensation``, the source components, a
  topological order and a BFS spanning tree.

The time to read (validate) the matrices once, ``verify.inputs.sensing_matrices``, is printed
beside them as the floor.  Milliseconds per window and the ratios.

    python benchmarks/completeness.py            # 10^4 agents, windows of 20, 40 matrices
    python benchmarks/completeness.py --quick    # 2000 agents, windows of 10, 15 matrices
"""

from __future__ import annotations

import argparse
import time

import networkx as nx
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from verify.completeness import check_sequence
from verify.inputs import sensing_matrices


def random_sequence(n: int, k: int, links_per_matrix: int, seed: int) -> list[sp.csr_array]:
    """K sparse matrices; their union over a window contains a random spanning tree."""
    rng = np.random.default_rng(seed)
    order = rng.permutation(n)
    parent = order[rng.integers(0, np.arange(1, n))]  # a random tree rooted at order[0]
    tree_receivers = order[1:]
    mats = []
    for m in range(k):
        rows = rng.integers(0, n, links_per_matrix)
        cols = rng.integers(0, n, links_per_matrix)
        share = tree_receivers[m % 2 :: 2]  # every link of the tree is in every other matrix
        rows = np.concatenate([rows, share, np.arange(n)])
        cols = np.concatenate([cols, parent[m % 2 :: 2], np.arange(n)])
        s = sp.csr_array((np.ones(rows.size), (rows, cols)), shape=(n, n))
        s.data[:] = 1.0
        mats.append(s)
    return mats


def networkx_baseline(mats: list[sp.csr_array], window: int) -> bool:
    n = mats[0].shape[0]
    for start in range(len(mats) - window + 1):
        union = sum(mats[start : start + window][1:], mats[start]).tocoo()
        graph = nx.DiGraph()
        graph.add_nodes_from(range(n))
        graph.add_edges_from(
            (int(j), int(i)) for i, j in zip(union.row, union.col, strict=True) if i != j
        )
        cond = nx.condensation(graph)
        sources = [c for c in cond.nodes if cond.in_degree(c) == 0]
        if len(sources) != 1:
            return False
        list(nx.topological_sort(cond))
        root = next(iter(cond.nodes[sources[0]]["members"]))
        nx.bfs_tree(graph, root)
    return True


def csgraph_baseline(mats: list[sp.csr_array], window: int) -> bool:
    """The plain loop: each window's union summed, its strong components, its sources."""
    for start in range(len(mats) - window + 1):
        union = mats[start]
        for m in mats[start + 1 : start + window]:
            union = union + m
        count, labels = connected_components(union, directed=True, connection="strong")
        coo = union.tocoo()
        between = labels[coo.row] != labels[coo.col]
        receives = np.zeros(count, dtype=bool)
        receives[labels[coo.row[between]]] = True
        if int((~receives).sum()) != 1:
            return False
    return True


def best_of(repeats: int, fn) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    n, k, window, links = (2000, 15, 10, 2000) if args.quick else (10_000, 40, 20, 10_000)
    mats = random_sequence(n, k, links, seed=0)
    windows = k - window + 1
    ours = check_sequence(mats, window=window)
    base = networkx_baseline(mats, window)
    plain = csgraph_baseline(mats, window)
    if not (ours.holds == base == plain):
        raise SystemExit(
            f"verdicts differ: optcoord {ours.holds}, networkx {base}, csgraph {plain}"
        )
    t_read = best_of(3, lambda: sensing_matrices(mats))
    t_ours = best_of(3, lambda: check_sequence(mats, window=window))
    t_verdict = best_of(3, lambda: check_sequence(mats, window=window, witness=False))
    t_plain = best_of(3, lambda: csgraph_baseline(mats, window))
    t_base = best_of(1, lambda: networkx_baseline(mats, window))
    nnz = int(np.mean([m.nnz for m in mats]))
    per = 1e3 / windows
    print(f"{n} agents, {k} matrices (~{nnz} nonzeros each), window {window}: {windows} windows")
    print(f"verdict (all three): {'complete' if ours.holds else 'not complete'}")
    print(f"reading the matrices once (floor):       {t_read * 1e3:8.1f} ms in all")
    print(f"optcoord check_sequence, verdict only:   {per * t_verdict:8.2f} ms/window")
    print(f"optcoord check_sequence, with witnesses: {per * t_ours:8.2f} ms/window")
    print(f"csgraph per-window loop (verdict):       {per * t_plain:8.2f} ms/window")
    print(f"networkx condensation baseline:          {per * t_base:8.2f} ms/window")
    print(f"ratio csgraph loop / optcoord verdict:        {t_plain / t_verdict:.2f}x (target >= 3)")
    print(f"ratio csgraph loop / optcoord with witnesses: {t_plain / t_ours:.2f}x")
    print(f"ratio networkx / optcoord with witnesses:     {t_base / t_ours:.1f}x")


if __name__ == "__main__":
    main()
