"""Coverage study: ten robots with limited range from the ring C(0) (Figures 31-33).

The shared set-up is :mod:`studies.coverage_cases`.

    python -m studies.coverage_limited --out out/coverage_limited [--quick]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from studies.coverage_cases import run as run_cases


def run(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """Writes the figures and summary.json of this case."""
    return run_cases(out_dir, quick=quick, case="limited")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/coverage_limited")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    for key, data in run(args.out, quick=args.quick).items():
        print(key, data["status"], f"{data['cost_initial']:.4g} -> {data['cost_final']:.4g}")


if __name__ == "__main__":
    main()
