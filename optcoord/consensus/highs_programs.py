"""The small linear and mixed-integer programs of the contact solvers, on HiGHS through its own
Python interface (``highspy``, the package cvxpy installs for the same solver).

The contact solvers (:mod:`optcoord.consensus.contacts`) pose thousands of programs of a few
dozen variables in one simulation.  :func:`scipy.optimize.linprog` and
:func:`~scipy.optimize.milp` run the same HiGHS, but validate every option in Python on every
call - most of the cost of a program this small.  Here one ``Highs`` object per thread is
configured once per kind of program (LP: dual simplex, tight tolerances; MILP: no gap; one
thread) and each call passes only the model.  A program counts as solved only when HiGHS
reports it optimal.
"""

from __future__ import annotations

import threading
from typing import Any

import highspy
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from optcoord import native_output

__all__ = ["LP_TOLERANCE", "solve_program"]

FloatArray = NDArray[np.float64]

LP_TOLERANCE = 1e-10
"""Primal and dual feasibility tolerance of the LPs: tight, so that sliding agents move at
exactly one speed (the defaults, 1e-7, leave errors a settled answer would refuse)."""

_LOCAL = threading.local()

_OPTIONS: dict[str, dict[str, Any]] = {
    "lp": {
        "solver": "simplex",
        "simplex_strategy": 1,  # dual simplex, as scipy's 'highs-ds'
        "primal_feasibility_tolerance": LP_TOLERANCE,
        "dual_feasibility_tolerance": LP_TOLERANCE,
    },
    "milp": {"mip_rel_gap": 0.0},
    "milp without presolve": {"mip_rel_gap": 0.0, "presolve": "off"},
}


_THREADS = [1]
"""The thread count the solvers ask of HiGHS's process-wide pool: one, since on programs this
small its helper threads only synchronise (a campaign's task took 7-20% longer with them, and
8% more CPU time); 0 (the pool as it is) once another user of HiGHS in this process started the
pool with another count, which HiGHS then refuses to change (:func:`solve_program`).  The
other way round, a later run elsewhere in the process that asks HiGHS for an explicit count
other than one is refused by HiGHS, until ``highspy.Highs.resetGlobalScheduler(True)``."""


def _solver(kind: str) -> highspy.Highs:
    """This thread's HiGHS for one kind of program, configured on first use."""
    solvers: dict[str, highspy.Highs] = _LOCAL.__dict__.setdefault("solvers", {})
    solver = solvers.get(kind)
    if solver is None:
        solver = highspy.Highs()
        solver.setOptionValue("output_flag", False)
        solver.setOptionValue("threads", _THREADS[0])
        for name, value in _OPTIONS[kind].items():
            solver.setOptionValue(name, value)
        solvers[kind] = solver
    return solver


def solve_program(
    cost: FloatArray,
    matrix: FloatArray | sp.sparray,
    rows: tuple[FloatArray, FloatArray],
    columns: tuple[FloatArray, FloatArray],
    integer: NDArray[np.bool_] | None = None,
    kind: str = "lp",
) -> FloatArray | None:
    """Minimise ``cost @ x`` subject to ``rows[0] <= matrix @ x <= rows[1]`` and
    ``columns[0] <= x <= columns[1]`` (infinite bounds: ``np.inf``), the columns marked in
    ``integer`` integral.

    Parameters
    ----------
    kind : {"lp", "milp", "milp without presolve"}
        The options the program is solved with (see the module docstring).

    Returns
    -------
    ndarray or None
        The solution when HiGHS reports the model optimal, else None (infeasible, unbounded, or
        stopped short).
    """
    start, index, value, rows_count = _columns(matrix)
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = int(cost.size), rows_count
    lp.col_cost_ = np.asarray(cost, dtype=np.float64)
    lp.col_lower_, lp.col_upper_ = (np.asarray(b, dtype=np.float64) for b in columns)
    lp.row_lower_, lp.row_upper_ = (np.asarray(b, dtype=np.float64) for b in rows)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = start
    lp.a_matrix_.index_ = index
    lp.a_matrix_.value_ = value
    if integer is not None and integer.any():
        lp.integrality_ = [
            highspy.HighsVarType.kInteger if flag else highspy.HighsVarType.kContinuous
            for flag in integer.tolist()
        ]
    solver = _solver(kind)
    with native_output.silenced():
        solver.passModel(lp)
        if solver.run() == highspy.HighsStatus.kError and _pool_taken(solver):
            solver.run()
    if solver.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    return np.array(solver.getSolution().col_value, dtype=np.float64)


def _pool_taken(solver: highspy.Highs) -> bool:
    """Whether a run that HiGHS refused before it started (its answer to a thread count other
    than that of a pool another user of HiGHS started) is to be run again on the pool as it is;
    if so the solver, and every solver made from now on, asks for no count."""
    _, threads = solver.getOptionValue("threads")
    if solver.getModelStatus() != highspy.HighsModelStatus.kNotset or threads == 0:
        return False
    _THREADS[0] = 0
    solver.setOptionValue("threads", 0)
    return True


def _columns(
    matrix: FloatArray | sp.sparray,
) -> tuple[NDArray[np.int32], NDArray[np.int32], FloatArray, int]:
    """A matrix column by column, as HiGHS reads it: the start of each column's entries, their
    rows and values, and the number of rows.  A dense matrix (the contact programs' own) is read
    directly; scipy's CSC conversion costs more than the solve of a program this small."""
    if sp.issparse(matrix):
        csc = sp.csc_array(matrix)
        return (csc.indptr.astype(np.int32), csc.indices.astype(np.int32),
                csc.data.astype(np.float64), int(csc.shape[0]))  # fmt: skip
    dense = np.asarray(matrix, dtype=np.float64)
    columns, rows = np.nonzero(dense.T)  # column-major order of the nonzeros
    start = np.searchsorted(columns, np.arange(dense.shape[1] + 1)).astype(np.int32)
    return start, rows.astype(np.int32), dense.T[columns, rows], int(dense.shape[0])
