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

__all__ = ["TOLERANCE", "EqualitySolution", "GrowingLP", "solve_equality_lp"]

FloatArray = NDArray[np.float64]

_LOCAL = threading.local()


@dataclass(frozen=True)
class EqualitySolution:
    """An optimal solution: the point and the equality rows' duals (``d objective / d b``,
    the sign of scipy's ``eqlin.marginals``)."""

    x: FloatArray
    duals: FloatArray


TOLERANCE = 1e-10
"""HiGHS's primal and dual feasibility tolerance here (its default, 1e-7, is coarser than what
the Filippov checker decides: an elastic slack of 1e-8 between groups whose constant terms are
1e-7 of their gains)."""


_OPTIONS = (
    ("output_flag", False),
    ("primal_feasibility_tolerance", TOLERANCE),
    ("dual_feasibility_tolerance", TOLERANCE),
)


def _configure(solver: highspy.Highs) -> None:
    """Quiet, and to :data:`TOLERANCE`; an option HiGHS refuses is an error, not a default."""
    for name, value in _OPTIONS:
        if solver.setOptionValue(name, value) != highspy.HighsStatus.kOk:
            raise RuntimeError(f"HiGHS refused the option {name} = {value!r}")


def _columns(dense: FloatArray) -> tuple[NDArray[np.int32], NDArray[np.int32], FloatArray]:
    """A dense matrix column by column, as HiGHS reads it: the start of each column's nonzeros,
    their rows and their values."""
    columns, rows = np.nonzero(dense.T)  # column-major order of the nonzeros
    starts = np.searchsorted(columns, np.arange(dense.shape[1] + 1)).astype(np.int32)
    return starts, rows.astype(np.int32), dense.T[columns, rows]


def _sized(name: str, values: FloatArray, size: int) -> FloatArray:
    """``values`` as ``size`` floats; HiGHS would read a longer array's first ``size`` alone."""
    out = np.asarray(values, dtype=np.float64)
    if out.shape != (size,):
        raise ValueError(f"{name}: expected {size} values, got shape {out.shape}")
    return out


def _solver() -> highspy.Highs:
    solver = getattr(_LOCAL, "solver", None)
    if solver is None:
        solver = highspy.Highs()
        _configure(solver)
        _LOCAL.solver = solver
    return solver


def solve_equality_lp(
    cost: FloatArray, a_eq: FloatArray, b_eq: FloatArray, lower: FloatArray, upper: FloatArray
) -> EqualitySolution | None:
    """``min cost @ x`` subject to ``a_eq @ x = b_eq`` and ``lower <= x <= upper`` (``np.inf``
    for no bound), to :data:`TOLERANCE`.

    Returns
    -------
    EqualitySolution or None
        None unless HiGHS reports the model optimal (infeasible, unbounded, stopped).
    """
    dense = np.asarray(a_eq, dtype=np.float64)
    rows, cols = dense.shape
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = cols, rows
    lp.col_cost_ = _sized("cost", cost, cols)
    lp.col_lower_ = _sized("lower", lower, cols)
    lp.col_upper_ = _sized("upper", upper, cols)
    lp.row_lower_ = lp.row_upper_ = _sized("b_eq", b_eq, rows)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = _columns(dense)
    solver = _solver()
    solver.passModel(lp)
    return _optimum(solver)


class GrowingLP:
    """``min cost @ x`` subject to ``A x = b`` and bounds, whose columns are added between
    solves - column generation's restricted problem.  HiGHS keeps the model and its basis, so
    each solve after the first starts from the last optimum instead of from scratch.

    Parameters
    ----------
    b_eq : (rows,) ndarray
        The right-hand side; the columns come with :meth:`add_columns`.
    """

    def __init__(self, b_eq: FloatArray) -> None:
        self._solver = highspy.Highs()
        _configure(self._solver)
        b = np.asarray(b_eq, dtype=np.float64)
        self._rows = b.size
        none = np.zeros(0, dtype=np.int32)
        self._solver.addRows(b.size, b, b, 0, np.zeros(b.size, np.int32), none, np.zeros(0))

    def add_columns(
        self, cost: FloatArray, lower: FloatArray, upper: FloatArray, columns: FloatArray
    ) -> None:
        """Append the columns of ``columns`` (rows x k, dense) with their costs and bounds."""
        dense = np.asarray(columns, dtype=np.float64).reshape(self._rows, -1)
        count = dense.shape[1]
        starts, rows, values = _columns(dense)
        self._solver.addCols(
            count,
            _sized("cost", cost, count),
            _sized("lower", lower, count),
            _sized("upper", upper, count),
            int(values.size),
            starts[:-1],  # addCols takes each column's start, not the end
            rows,
            values,
        )

    def set_cost(self, column: int, value: float) -> None:
        """Change one column's cost (the next solve starts from the last basis)."""
        self._solver.changeColCost(column, value)

    def solve(self) -> EqualitySolution | None:
        """The optimum, or None unless HiGHS reports the model optimal."""
        return _optimum(self._solver)


def _optimum(solver: highspy.Highs) -> EqualitySolution | None:
    """Run ``solver``: its solution and duals when HiGHS reports the model optimal, else None."""
    solver.run()
    if solver.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    solution = solver.getSolution()
    return EqualitySolution(
        np.array(solution.col_value, dtype=np.float64),
        np.array(solution.row_dual, dtype=np.float64),
    )
