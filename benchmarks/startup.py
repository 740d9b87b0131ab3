"""Benchmark: start-up time of light commands against importing numpy and scipy.sparse.

Named baseline: ``python -c "import numpy, scipy.sparse"`` (the floor of any command that reads
a network).  Each command is run in a fresh process; the best of ``--repeat`` runs is kept.
Target: within 1.5x of the baseline.

    python benchmarks/startup.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time

from optcoord.io.examples import example_path


def _best(cmd: list[str], repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(cmd, capture_output=True, check=False)
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    exe = shutil.which("optcoord") or "optcoord"
    base = _best([sys.executable, "-c", "import numpy, scipy.sparse"], args.repeat)
    print(f"baseline (import numpy, scipy.sparse): {1e3 * base:.0f} ms")
    small = str(example_path("report_sequence_7.toml"))
    for argv in (["--version"], ["--help"], ["check", "completeness", small]):
        t = _best([exe, *argv], args.repeat)
        print(f"optcoord {' '.join(argv[:2])}: {1e3 * t:.0f} ms, ratio {t / base:.2f}")


if __name__ == "__main__":
    main()
