"""Report Sec. 5.1.3, Figures 10-13: the three nonlinear agents on the ring S, with the
report's bases and richer ones, each with its optimality report.

    python -m studies.mpi_nonlinear --out out/mpi_nonlinear [--quick]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from studies._common import optimality_study

EXAMPLE = "report_mpi_nonlinear.toml"


def run(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """One report per basis and ``summary.json`` with the final gap per agent."""
    return optimality_study(out_dir, EXAMPLE, quick=quick, full_information=False)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/mpi_nonlinear")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    summary = run(args.out, quick=args.quick)
    for name, case in summary["cases"].items():
        print(f"{name:28s} {case['status']:15s} final gaps {case['final_gaps']}")


if __name__ == "__main__":
    main()
