"""The ``balanced`` and ``fastest`` gain allocations as linear programs (cvxpy, Clarabel).

Parametrised (DPP: the bounds and budgets are
:class:`~cvxpy.expressions.constants.parameter.Parameter` values of one
:class:`~cvxpy.problems.problem.Problem`) so that each distinct matrix of a switching sequence
is built once and re-solved with the bounds and budgets of every instant it is in force; the
exact closed forms of the same problems are :mod:`optcoord.consensus.allocation`.  Imported
only by the ``lp`` method, so the closed-form path never loads cvxpy.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = ["LinkLP"]

FloatArray = NDArray[np.float64]


class LinkLP:
    """One cvxpy problem over the links of one matrix; bounds and budgets are parameters."""

    def __init__(
        self,
        n: int,
        receiver: NDArray[np.intp],
        sender: NDArray[np.intp],
        weights: FloatArray,
        objective: str,
    ) -> None:
        e = receiver.size
        self.n = n
        self.receiver, self.sender = receiver, sender
        self.lower = cp.Parameter(e, nonneg=True)
        self.upper = cp.Parameter(e, nonneg=True)
        self.budget = cp.Parameter(n, nonneg=True)
        self.alpha = cp.Variable(e)
        incidence = sp.csr_array((np.ones(e), (receiver, np.arange(e))), shape=(n, e))
        cons = [
            self.alpha >= self.lower,
            self.alpha <= self.upper,
            incidence @ self.alpha <= self.budget,
        ]
        self.relax = cp.Parameter(e, nonneg=True)
        self.t_max = cp.Parameter(n, nonneg=True)
        if objective == "balanced":
            t = cp.Variable(n)
            pick = sp.csr_array((np.ones(e), (np.arange(e), receiver)), shape=(e, n))
            cons += [cp.multiply(weights, pick @ t) <= self.alpha + self.relax, t <= self.t_max]
            goal = cp.Maximize(cp.sum(t))
        else:
            goal = cp.Maximize(weights @ self.alpha)
        self.problem = cp.Problem(goal, cons)
        if not self.problem.is_dcp(dpp=True):  # pragma: no cover - construction guarantees it
            raise RuntimeError("gain LP is not DPP")
        self.weights = weights

    def solve(
        self,
        lower: FloatArray,
        upper: FloatArray,
        budget: FloatArray,
        present: NDArray[np.bool_],
        has_links: NDArray[np.bool_],
    ) -> tuple[FloatArray | None, str]:
        big = 10.0 * (
            1.0 + float(np.max(upper, initial=0.0)) / float(np.min(self.weights, initial=1.0))
        )
        self.lower.value, self.upper.value, self.budget.value = lower, upper, budget
        self.relax.value = np.where(present, 0.0, big)
        self.t_max.value = np.where(has_links, big, 0.0)
        try:
            self.problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError as exc:
            return None, f"solver error: {exc}"
        status = self.problem.status
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and self.alpha.value is not None:
            return np.asarray(self.alpha.value, dtype=np.float64), (
                "optimal" if status == cp.OPTIMAL else "optimal_inaccurate"
            )
        return None, str(status)
