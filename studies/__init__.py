"""Reproductions of the report's simulations, one module per figure group; the demo.

Each study is a function ``run(out_dir, *, quick=False)`` returning its summary; tests run them
with ``quick=True``.  :data:`STUDIES` names them, :func:`run_study` runs one and :func:`main`
is the command line of one (``python -m studies NAME``, as ``optcoord study NAME``).
:mod:`studies.demo` (``optcoord demo``) runs them all.

The top layer below the command line: may import every optcoord layer and :mod:`verify`.
"""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path
from typing import Any

__all__ = ["STUDIES", "claim_lines", "claims_agree", "main", "run_study"]

STUDIES = {
    "example1": "studies.example1:run",
    "delay_consensus": "studies.delay_consensus:run",
    "four_robots": "studies.four_robots:run",
    "mpi_linear": "studies.mpi:run_linear",
    "mpi_nonlinear": "studies.mpi:run_nonlinear",
    "qlearning": "studies.qlearning:run",
    "adaptive_tracking": "studies.adaptive_tracking:run",
    "formation_shapes": "studies.formation_shapes:run",
    "formation_observers": "studies.formation_observers:run",
    "coverage_full": "studies.coverage:run_full",
    "coverage_limited": "studies.coverage:run_limited",
    "recorded_data": "studies.recorded_data:run",
    "campaign_standard_vs_theorem": "studies.campaign_standard_vs_theorem:run",
}
"""Study name -> ``module:function``."""


def run_study(name: str, out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """Run the study ``name`` (a key of :data:`STUDIES`) into ``out_dir``; its summary."""
    if name not in STUDIES:
        raise ValueError(f"unknown study {name!r}; known: {', '.join(STUDIES)}")
    module, function = STUDIES[name].split(":")
    result: dict[str, Any] = getattr(importlib.import_module(module), function)(
        out_dir, quick=quick
    )
    return result


def claims_agree(summary: dict[str, Any]) -> bool:
    """Every claim of the report that the study declares agrees with its measurement."""
    claims = summary.get("claims", [])
    return bool(claims) and all(c["agrees"] for c in claims)


def claim_lines(summary: dict[str, Any]) -> list[str]:
    """One line per claim: whether the measurement agrees with what the study declares."""
    lines = []
    for c in summary.get("claims", []):
        if c["expected"]:
            head = "REPRODUCED" if c["reproduced"] else "NOT REPRODUCED (unexpected)"
        else:
            head = "REPRODUCED (unexpected)" if c["reproduced"] else "NOT REPRODUCED (as declared)"
        line = f"{head}: {c['statement']} [{c['source']}]: {c['measured']}"
        if not c["expected"]:
            line += f"; why: {c['why']}"
        lines.append(line)
    return lines or ["NO CLAIM: the study declares nothing it reproduces"]


def main(argv: list[str] | None = None) -> int:
    """``python -m studies NAME [--out DIR] [--quick]``: run the study, print its claim lines;
    0 when every claim agrees with its declaration, 1 otherwise."""
    parser = argparse.ArgumentParser(prog="python -m studies", description=__doc__.splitlines()[0])
    parser.add_argument("name", choices=sorted(STUDIES))
    parser.add_argument("--out", help="output folder (default out/NAME)")
    parser.add_argument("--quick", action="store_true", help="the reduced size the tests run")
    args = parser.parse_args(argv)
    out = args.out or f"out/{args.name}"
    summary = run_study(args.name, out, quick=args.quick)
    for line in claim_lines(summary):
        print(line)
    print(f"wrote {out}/summary.json")
    return 0 if claims_agree(summary) else 1
