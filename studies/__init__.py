"""Reproductions of the report's simulations, one module per figure group.

Each study is a module with ``run(out_dir, *, quick=False)`` returning its summary and a
``main()`` guard; tests run them with ``quick=True``.  :data:`STUDIES` names them.
"""

from __future__ import annotations

STUDIES = {
    "example1": "studies.example1",
    "delay_consensus": "studies.delay_consensus",
    "four_robots": "studies.four_robots",
    "mpi_linear": "studies.mpi_linear",
    "mpi_nonlinear": "studies.mpi_nonlinear",
    "qlearning": "studies.qlearning",
    "adaptive_tracking": "studies.adaptive_tracking",
    "formation_shapes": "studies.formation_shapes",
    "formation_observers": "studies.formation_observers",
    "coverage_full": "studies.coverage_full",
    "coverage_limited": "studies.coverage_limited",
}
"""Study name -> module."""
