"""Report Sec. 5.1.3, Figures 6-9: three single integrators on the ring S, Q_ij = 1,
R_i = 0.25, x(0) = (0.5, 0.2, 0.3): policy iteration with the report's single-node bases and
with the full-information quadratic bases, each with its optimality report.

    python -m studies.mpi_linear --out out/mpi_linear [--quick]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from studies._common import optimality_study

EXAMPLE = "report_mpi_ring.toml"


def run(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """Writes one report per basis (``report/``, ``quadratic_full_information/``) and
    ``summary.json`` with the final gap per agent."""
    return optimality_study(out_dir, EXAMPLE, quick=quick, full_information=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/mpi_linear")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    summary = run(args.out, quick=args.quick)
    for name, case in summary["cases"].items():
        print(f"{name:28s} {case['status']:15s} final gaps {case['final_gaps']}")


if __name__ == "__main__":
    main()
