"""Benchmark: the contraction check (18)-(19) when no window is complete, the case it exists to
diagnose.

A run of K instants on a network that is never complete (four agents, no links), so that every
window search runs to the end.  Named baseline: the search it replaced - for each instant, every
end re-checked by completeness of the union of k..end-1 (O(K^2) checks of unions of up to K
matrices) - timed in the same run against the two-pointer search of
:func:`verify.lyapunov.check_contraction` (O(K) checks).  Prints both times and the ratio; the
two searches must agree.

    python benchmarks/contraction.py [--instants 150 300 600]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from problems import first_complete_windows

from verify.lyapunov import _shortest_complete_windows, check_contraction


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instants", type=int, nargs="+", default=[75, 150, 300])
    args = parser.parse_args()
    for k in args.instants:
        mats = [np.eye(4, dtype=np.int8)] * k
        t = np.linspace(0.0, float(k), k + 1)
        x = np.tile(np.arange(4.0)[:, None], (k + 1, 1, 1))
        start = time.perf_counter()
        verdict = check_contraction(t, x, np.arange(float(k)), np.stack(mats))
        fast = time.perf_counter() - start
        start = time.perf_counter()
        baseline = first_complete_windows(mats)
        slow = time.perf_counter() - start
        assert baseline == _shortest_complete_windows(mats) == []
        print(
            f"K = {k:4d}: two-pointer check_contraction {fast * 1e3:8.1f} ms "
            f"({verdict.message}); exhaustive search (baseline) {slow:7.2f} s; "
            f"ratio {slow / fast:7.0f}x"
        )


if __name__ == "__main__":
    main()
