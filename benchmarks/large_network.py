"""Benchmark: a 100,000-agent network given by ``edges``, from the problem file to the verdicts.

Writes a problem file of N agents and K matrices (random links whose union holds a random
spanning tree) with random initial states, then

1. times ``load_problem`` and ``check_sequence`` on it and reports the peak memory of the
   process (``ru_maxrss``).  Named baseline: networkx deciding the same question on the same
   union (``nx.condensation`` and its source components);
2. runs a short ``synth gains`` through the command line (synthesis on the links, exact
   simulation, the three verdicts, the run directory written) and reports its time, events and
   the peak memory of the process (target: under 2 GB).  There is no dense baseline to time:
   one N x N float64 array is 80 GB at 10^5 agents; the script prints that size.

    python benchmarks/large_network.py [--agents 100000] [--matrices 3] [--horizon 0.05]
"""

from __future__ import annotations

import argparse
import json
import resource
import tempfile
import time
from pathlib import Path

import networkx as nx
import numpy as np
import scipy.sparse as sp

from optcoord.cli import main as optcoord_main
from optcoord.io.problem_file import load_problem
from verify.completeness import check_sequence


def peak_gib() -> float:
    """The peak resident memory of this process so far."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # KiB -> GiB


def problem_text(n: int, k: int, seed: int) -> str:
    rng = np.random.default_rng(seed)
    order = rng.permutation(n)
    parent = order[rng.integers(0, np.arange(1, n))]  # a random tree rooted at order[0]
    lists = []
    for m in range(k):
        share = np.arange(1 + m, n, k)  # the tree's links, spread over the k matrices
        extra = rng.integers(0, n, (n // 10, 2))
        pairs = np.vstack([np.column_stack([order[share], parent[share - 1]]), extra])
        pairs = pairs[pairs[:, 0] != pairs[:, 1]]
        lists.append("[" + ", ".join(f"[{i}, {j}]" for i, j in pairs) + "]")
    return (
        f"[network]\nagents = {n}\nperiodic = true\nedges = [\n  "
        + ",\n  ".join(lists)
        + '\n]\n[[agents]]\npreset = "single_integrator"\ncount = '
        + f"{n}\ninitial = ["
        + ", ".join(f"[{v:.9f}]" for v in rng.uniform(0, 1, n))
        + "]\n"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=100_000)
    parser.add_argument("--matrices", type=int, default=3)
    parser.add_argument("--horizon", type=float, default=0.05)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "large.toml"
        path.write_text(problem_text(args.agents, args.matrices, 0))
        size = path.stat().st_size
        start = time.perf_counter()
        problem = load_problem(path)
        loaded = time.perf_counter() - start
        mats = problem.network.sparse_matrices()
        start = time.perf_counter()
        verdict = check_sequence(mats, periodic=True)
        checked = time.perf_counter() - start
        union = sum(m for m in mats)
        start = time.perf_counter()
        graph = nx.DiGraph()
        graph.add_nodes_from(range(args.agents))
        rows, cols = sp.coo_array(union).coords
        graph.add_edges_from(zip(cols.tolist(), rows.tolist(), strict=True))  # j -> i
        dag = nx.condensation(graph)
        sources = [c for c in dag.nodes if dag.in_degree(c) == 0]
        baseline = time.perf_counter() - start
        assert verdict.holds == (len(sources) == 1)
        checked_peak = peak_gib()
        del graph, dag, problem
        out = Path(tmp) / "run"
        start = time.perf_counter()
        status = optcoord_main(
            ["synth", "gains", str(path), "--horizon", str(args.horizon), "--out", str(out)]
        )
        synth = time.perf_counter() - start
        info = json.loads((out / "run.json").read_text())
        written = sum(f.stat().st_size for f in out.iterdir()) / 2**20
    print(f"{args.agents} agents, {args.matrices} matrices, file {size / 2**20:.1f} MiB")
    print(f"load_problem {loaded:.2f} s; check_sequence {checked:.2f} s ({verdict.message})")
    print(f"networkx baseline {baseline:.2f} s; ratio {baseline / checked:.1f}x")
    print(f"peak memory of the process after the completeness check {checked_peak:.2f} GiB")
    print(
        f"synth gains to t = {args.horizon:g} s: exit {status}, {synth:.1f} s, "
        f"{info['events']} events, {union.nnz - args.agents} links in the union; "
        f"run directory {written:.0f} MiB"
    )
    print(
        f"verdicts: consistency {info['consistency']['holds']}, gain conditions "
        f"{info['gain_conditions']['holds']}, Lyapunov {info['lyapunov']['holds']} "
        f"({info['lyapunov']['message']})"
    )
    print(
        f"peak memory of the process {peak_gib():.2f} GiB (one dense N x N float64 array: "
        f"{8 * args.agents**2 / 1e9:.0f} GB)"
    )


if __name__ == "__main__":
    main()
