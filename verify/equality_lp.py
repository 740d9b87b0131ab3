"""The checkers' linear programs in equality form, on HiGHS through its own Python interface.

``min c @ x`` subject to ``A x = b`` and bounds on x: what the Filippov checker poses thousands
of times per run (the hull of a tied group's fields, and the rounds of its column generation).
:func:`scipy.optimize.linprog` runs the same solver, but its per-call option checking costs more
than a program of a few hundred columns; here each call passes only the model to a ``Highs``
object configured once per thread.  Shares no code with optcoord.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import highspy
import numpy as np
from numpy.typing import NDArray

__all__ = ["EqualitySolution", "solve_equality_lp"]

FloatArray = NDArray[np.float64]

_LOCAL = threading.local()


@dataclass(frozen=True)
class EqualitySolution:
    """An optimal solution: the point and the equality rows' duals (``d objective / d b``,
    the sign of scipy's ``eqlin.marginals``)."""

    x: FloatArray
    duals: FloatArray


def _solver() -> highspy.Highs:
    solver = getattr(_LOCAL, "solver", None)
    if solver is None:
        solver = highspy.Highs()
        solver.setOptionValue("output_flag", False)
        _LOCAL.solver = solver
    return solver


def solve_equality_lp(
    cost: FloatArray, a_eq: FloatArray, b_eq: FloatArray, lower: FloatArray, upper: FloatArray
) -> EqualitySolution | None:
    """``min cost @ x`` subject to ``a_eq @ x = b_eq`` and ``lower <= x <= upper`` (``np.inf``
    for no bound), with HiGHS's default tolerances (scipy's ``method="highs"``).

    Returns
    -------
    EqualitySolution or None
        None unless HiGHS reports the model optimal (infeasible, unbounded, stopped).
    """
    dense = np.asarray(a_eq, dtype=np.float64)
    rows, cols = dense.shape
    columns, row_index = np.nonzero(dense.T)  # column-major order of the nonzeros
    starts = np.searchsorted(columns, np.arange(cols + 1)).astype(np.int32)
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = cols, rows
    lp.col_cost_ = np.asarray(cost, dtype=np.float64)
    lp.col_lower_ = np.asarray(lower, dtype=np.float64)
    lp.col_upper_ = np.asarray(upper, dtype=np.float64)
    lp.row_lower_ = lp.row_upper_ = np.asarray(b_eq, dtype=np.float64)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = starts
    lp.a_matrix_.index_ = row_index.astype(np.int32)
    lp.a_matrix_.value_ = dense.T[columns, row_index]
    solver = _solver()
    solver.passModel(lp)
    solver.run()
    if solver.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    solution = solver.getSolution()
    return EqualitySolution(
        np.array(solution.col_value, dtype=np.float64),
        np.array(solution.row_dual, dtype=np.float64),
    )
