"""Gain synthesis for the discontinuous cooperative control (report Sec. 4.2): Theorems 1 and 2.

The control of report (12)/(16) is ``u_l = sum_j alpha_lj sgn(x_j(t - tau_lj) - x_l(t))`` with
gains held on ``[t_k, t_{k+1})``.  At each switching instant every agent gets the bound B_l of
:func:`optcoord.consensus.bounds.theorem_bounds` on its total gain.  The inequality is strict,
so the synthesis keeps ``sum_j alpha_lj <= (1 - margin) B_l``.  Case 1 agents get the total
``equal_gain``.  An agent with no neighbours has no gains.

Objectives (:data:`~optcoord.consensus.names.OBJECTIVES`) distribute the total over the links
present in S(t_k):

* ``balanced`` (default): maximise the smallest weighted gain ``min_j alpha_lj / w_lj``, as a
  max-min fair (water-filling) allocation, so every present link stays active;
* ``fastest``: maximise ``sum_j w_lj alpha_lj`` (may leave links at zero gain, which removes
  them from the effective topology);
* ``report``: the paper's simple choice (12), ``alpha_lj = B_l / (|N_l| + 1)``;
* ``standard``: gain (11), ``alpha_lj = 1 / (|N_l| + 1)``, which ignores the theorem and is the
  one Example 1 shows can fail.

``balanced`` and ``fastest`` are linear programs, solved in cvxpy by Clarabel from
parametrised (DPP) problems built once - one per distinct matrix of the sequence, re-solved
whenever that matrix is in force; both also have an exact closed form (the default path,
tested against the LP).  ``report`` and ``standard`` are formulas: per-link caps and ``u_max``
clip them; link lower bounds apply to the two LP objectives only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.consensus.allocation import greedy_fill_links, water_fill_links
from optcoord.consensus.bounds import (
    CASE_EQUAL,
    THEOREMS,
    every_coordinate,
    link_bounds,
    link_ties,
)
from optcoord.consensus.gain_result import (
    INACCURATE,
    INFEASIBLE,
    OPTIMAL,
    SOLVER_ERROR,
    STATUSES,
    GainResult,
)
from optcoord.consensus.gain_settings import METHODS, GainSettings, LinkValues
from optcoord.consensus.names import OBJECTIVES
from optcoord.errors import DimensionError
from optcoord.model.network import SwitchingSequence

if TYPE_CHECKING:
    from optcoord.consensus.link_lp import LinkLP

__all__ = [
    "METHODS",
    "OBJECTIVES",
    "STATUSES",
    "GainResult",
    "GainSettings",
    "GainSynthesizer",
]

FloatArray = NDArray[np.float64]


class GainSynthesizer:
    """Synthesise Theorem 1/2 gains at every switching instant of one network.

    For the LP path, one cvxpy problem per distinct matrix of the sequence is built on first
    use, with the bounds, budgets and active links as DPP parameters, and re-solved at every
    instant that matrix is in force.

    Parameters
    ----------
    sequence : SwitchingSequence
        Matrices, ``dwell_upper`` (c_upper) and delays (r = ``delay_bound``).
    theorem : {1, 2}
    settings : GainSettings
    """

    def __init__(
        self, sequence: SwitchingSequence, *, theorem: int = 1, settings: GainSettings | None = None
    ) -> None:
        if theorem not in THEOREMS:
            raise ValueError(f"theorem: expected 1 or 2, got {theorem!r}")
        self.sequence = sequence
        self.theorem = theorem
        self.settings = settings or GainSettings()
        n = sequence.n_agents
        s = self.settings
        self.cap = LinkValues(s.link_cap, n, "link_cap", minimum=0.0, strict=True)
        self.lower = LinkValues(s.link_lower, n, "link_lower", minimum=0.0, strict=False)
        self.weights = LinkValues(s.link_weights, n, "link_weights", minimum=0.0, strict=True)
        self.denominator = (
            sequence.dwell_upper
            if theorem == 1
            else max(sequence.dwell_upper, sequence.delay_bound)
        )
        # one number for every link's weight, lower bound and cap: balanced is an equal share
        self._uniform = self.cap.is_scalar and self.lower.is_scalar and self.weights.is_scalar
        self._lps: dict[int, LinkLP] = {}  # one parametrised LP per distinct matrix
        self._patterns: dict[int, _Links] = {}

    def links_at(self, k: int) -> NDArray[np.bool_]:
        """``(N, N)`` bool: the links of S(t_k), diagonal excluded."""
        present = self.sequence.matrices[self.sequence.index_at_instant(k)].to_dense() != 0
        np.fill_diagonal(present, False)
        return present

    def synthesize(
        self, k: int, time: float, x: ArrayLike, seen: ArrayLike | None = None
    ) -> GainResult:
        """Gains for instant k from the states (and the delayed values agents have).

        Parameters
        ----------
        k : int
            Index of the switching instant.
        time : float
            t_k (reported only).
        x : (N,) or (N, n) array_like
            ``x(t_k)``.
        seen : (N, N, n) array_like, optional
            ``seen[l, j] = x_j(t_k - tau_lj)``; default ``x_j(t_k)`` (no delay).

        Returns
        -------
        GainResult
            With dense (N, N) gains; :meth:`synthesize_links` is the same synthesis on the
            links alone.
        """
        xs = self._states(x)
        pattern = self._pattern(k)
        n_agents = xs.shape[0]
        link_seen = None
        if seen is not None:
            values = np.asarray(seen, dtype=np.float64)
            if values.shape != (n_agents, *xs.shape):
                raise DimensionError(
                    f"seen: expected shape {(n_agents, *xs.shape)}, got {values.shape}"
                )
            link_seen = values[pattern.rows, pattern.cols]
        result = self._on_links(k, time, xs, pattern, link_seen)
        alpha = np.zeros((n_agents, n_agents))
        alpha[pattern.rows, pattern.cols] = result.link_alpha
        return result.with_matrix(alpha)

    def synthesize_links(
        self, k: int, time: float, x: ArrayLike, seen: ArrayLike | None = None
    ) -> GainResult:
        """:meth:`synthesize` on the links of S(t_k) alone: memory O(N + links), never N x N.

        ``seen`` is (E, n): for each off-diagonal link of S(t_k) in CSR order (row by row,
        columns ascending, as :meth:`~optcoord.model.network.Topology.edges` lists them), the
        value its receiver has of its sender; default ``x_j(t_k)``.  The result's ``alpha`` is
        a CSR array with exactly those links (explicit zeros included).
        """
        xs = self._states(x)
        pattern = self._pattern(k)
        link_seen = None
        if seen is not None:
            link_seen = np.asarray(seen, dtype=np.float64)
            link_seen = link_seen[:, None] if link_seen.ndim == 1 else link_seen
            if link_seen.shape != (pattern.rows.size, xs.shape[1]):
                raise DimensionError(
                    f"seen: expected shape ({pattern.rows.size}, {xs.shape[1]}), "
                    f"got {np.shape(seen)}"
                )
        return self._on_links(k, time, xs, pattern, link_seen)

    # -- pieces --------------------------------------------------------------------------------
    def _states(self, x: ArrayLike) -> FloatArray:
        xs = np.asarray(x, dtype=np.float64)
        xs = xs[:, None] if xs.ndim == 1 else xs
        n_agents = self.sequence.n_agents
        if xs.ndim != 2 or xs.shape[0] != n_agents:
            raise DimensionError(
                f"x: expected shape ({n_agents},) or ({n_agents}, n), got {xs.shape}"
            )
        if not np.all(np.isfinite(xs)):
            raise DimensionError("x/seen: states must be finite")
        return xs

    def _pattern(self, k: int) -> _Links:
        index = self.sequence.index_at_instant(k)
        pattern = self._patterns.get(index)
        if pattern is None:
            edges = self.sequence.matrices[index].edges()
            rows, cols = edges[:, 0], edges[:, 1]
            indptr = np.concatenate(
                [[0], np.cumsum(np.bincount(rows, minlength=self.sequence.n_agents))]
            ).astype(np.intp)
            pattern = self._patterns[index] = _Links(index, rows, cols, indptr, np.diff(indptr))
        return pattern

    def _on_links(
        self, k: int, time: float, xs: FloatArray, links: _Links, seen: FloatArray | None
    ) -> GainResult:
        # Long on purpose: the synthesis of one instant in the order of the report - cases and
        # bounds, budgets, feasibility, ties, then the objective - on one set of link arrays.
        # It is the hot path of every simulation (benchmarks/gains.py): each numpy call counts.
        if seen is None:
            values = xs[links.cols]
        elif np.all(np.isfinite(seen)):
            values = seen
        else:
            raise DimensionError("x/seen: states must be finite")
        s = self.settings
        own = xs[links.rows]
        close = link_ties(own, values, s.tie_tolerance, xs)  # taken as equal (link_snap_ties)
        tied = every_coordinate(close)
        if close.any():
            values = np.where(close, own, values)
        bound, cases = link_bounds(xs, links.indptr, values, self.denominator, links.degree)
        all_equal = every_coordinate(cases == CASE_EQUAL)
        budget = (1.0 - s.margin) * bound
        if all_equal.any():
            budget = np.where(all_equal, s.equal_gain, budget)
        if s.u_max < math.inf:
            budget = np.minimum(budget, s.u_max)
        common: dict[str, Any] = {
            "instant": k,
            "time": float(time),
            "bound": bound,
            "budget": budget,  # 0 without neighbours: their bound is 0, never case 1
            "cases": cases,
        }
        if s.objective in ("report", "standard"):
            alpha = self._formula(links, links.degree, bound, all_equal)
            return self._result(
                OPTIMAL, f"gains ({s.objective}) at instant {k}", links, alpha, common
            )
        if not self.lower.is_zero:  # zero lower bounds are always feasible
            lower, cap = self._link_limits(links)
            infeasible = self._check_feasible(links, lower, cap, budget, bound, k, time)
            if infeasible is not None:
                agent, message = infeasible
                return self._result(
                    INFEASIBLE, message, links, np.zeros(links.rows.size), common, agent=agent
                )
        active = None
        if s.exclude_ties and tied.any():
            tied &= ~all_equal[links.rows]
            keep = np.bincount(links.rows[~tied], minlength=xs.shape[0]) > 0
            active = ~tied | ~keep[links.rows]  # never leave an agent without links
        if s.method == "lp":
            every = np.ones(links.rows.size, dtype=bool) if active is None else active
            return self._solve_lp(links, every, *self._link_limits(links), budget, common)
        alpha = self._closed_form(links, active, budget)
        message = f"gains ({s.objective}, closed form) at instant {k}"
        return self._result(OPTIMAL, message, links, alpha, common)

    def _link_limits(self, links: _Links) -> tuple[FloatArray, FloatArray]:
        """The lower bounds and caps of the links."""
        return self.lower.on(links.rows, links.cols), self.cap.on(links.rows, links.cols)

    def _closed_form(
        self, links: _Links, active: NDArray[np.bool_] | None, budget: FloatArray
    ) -> FloatArray:
        """The exact optimum of the objective on the active links (``None``: all of them)."""
        if self.settings.objective == "balanced" and self._uniform:
            # equal weights, one lower bound and one cap for every link: the max-min fair
            # allocation is the equal share budget / (active links), clipped to the cap (the
            # share is above the lower bound whenever the instant is feasible)
            count = (
                links.degree
                if active is None
                else np.bincount(links.rows[active], minlength=budget.size)
            )
            share = (budget / np.maximum(count, 1))[links.rows]
            cap_all = float(self.cap.value)
            share = np.minimum(share, cap_all) if cap_all < math.inf else share
            return share if active is None else np.where(active, share, 0.0)
        lower, cap = self._link_limits(links)
        upper = np.minimum(cap, budget[links.rows])
        weights = self.weights.on(links.rows, links.cols)
        kernel = greedy_fill_links if self.settings.objective == "fastest" else water_fill_links
        if active is None:
            return kernel(lower, upper, weights, budget, links.indptr)
        sub = _subset(links, active)
        alpha = np.zeros(links.rows.size)
        alpha[active] = kernel(lower[active], upper[active], weights[active], budget, sub.indptr)
        return alpha

    def _result(
        self,
        status: str,
        message: str,
        links: _Links,
        alpha: FloatArray,
        common: dict[str, Any],
        *,
        agent: int | None = None,
    ) -> GainResult:
        return GainResult.on_links(
            alpha,
            self.sequence.n_agents,
            (links.rows, links.cols, links.indptr),
            status=status,
            success=status == OPTIMAL,
            message=message,
            agent=agent,
            **common,
        )

    def _check_feasible(
        self,
        links: _Links,
        lower: FloatArray,
        cap: FloatArray,
        budget: FloatArray,
        bound: FloatArray,
        k: int,
        time: float,
    ) -> tuple[int, str] | None:
        over_cap = np.flatnonzero(lower > cap)
        if over_cap.size:
            e = int(over_cap[0])
            l, j = int(links.rows[e]), int(links.cols[e])
            return l, (
                f"infeasible at instant {k} (t = {time:g} s): agent {l}: lower bound "
                f"{lower[e]:g} on link from {j} exceeds its cap {cap[e]:g}"
            )
        need = np.bincount(links.rows, weights=lower, minlength=budget.size)
        short = np.flatnonzero(need > budget)
        if short.size == 0:
            return None
        l = int(short[0])
        what = (
            f"u_max = {self.settings.u_max:g}"
            if budget[l] == self.settings.u_max
            else f"(1 - margin) x Theorem {self.theorem} bound = {budget[l]:g} (bound {bound[l]:g})"
        )
        return l, (
            f"infeasible at instant {k} (t = {time:g} s): agent {l}: its link lower bounds "
            f"sum to {need[l]:g}, above {what}"
        )

    def _formula(
        self,
        links: _Links,
        degree: NDArray[np.intp],
        bound: FloatArray,
        all_equal: NDArray[np.bool_],
    ) -> FloatArray:
        s = self.settings
        deg = degree.astype(float)
        if s.objective == "standard":  # report (11): s_lj / sum_i s_li, the diagonal included
            per = 1.0 / (deg + 1.0)
        else:  # report (12), the same selection for cases 3 and 4; case 1: equal_gain shared
            with np.errstate(divide="ignore", invalid="ignore"):
                per = np.where(all_equal, s.equal_gain / np.maximum(deg, 1.0), bound / (deg + 1.0))
        alpha = np.minimum(per[links.rows], self.cap.on(links.rows, links.cols))
        total = np.bincount(links.rows, weights=alpha, minlength=deg.size)
        scale = np.where(total > s.u_max, s.u_max / np.where(total > 0, total, 1.0), 1.0)
        return np.asarray(alpha * scale[links.rows], dtype=np.float64)

    def _solve_lp(
        self,
        links: _Links,
        active: NDArray[np.bool_],
        lower: FloatArray,
        cap: FloatArray,
        budget: FloatArray,
        common: dict[str, Any],
    ) -> GainResult:
        """Solve the LP of the instant's matrix: built on first use, then only re-parametrised.

        Its variables are the links of that matrix; links switched off at this instant (ties
        excluded) get zero bounds through the parameters."""
        lp = self._lps.get(links.index)
        if lp is None:
            from optcoord.consensus.link_lp import LinkLP  # cvxpy, for this method only

            lp = self._lps[links.index] = LinkLP(
                self.sequence.n_agents,
                links.rows,
                links.cols,
                self.weights.on(links.rows, links.cols),
                self.settings.objective,
            )
        low = np.where(active, lower, 0.0)
        upper = np.where(active, np.minimum(cap, budget[links.rows]), 0.0)
        has = np.bincount(links.rows[active], minlength=budget.size) > 0
        values, status = lp.solve(low, upper, budget, active, has)
        k = common["instant"]
        if values is None:
            return self._result(
                SOLVER_ERROR if status != "infeasible" else INFEASIBLE,
                f"LP at instant {k}: cvxpy/Clarabel status {status}",
                links,
                np.zeros(links.rows.size),
                common,
            )
        alpha = np.clip(values, low, upper)
        if status == "optimal":
            message = f"gains ({self.settings.objective}, LP) at instant {k}"
            return self._result(OPTIMAL, message, links, alpha, common)
        return self._result(
            INACCURATE, f"LP at instant {k}: cvxpy status {status}", links, alpha, common
        )


@dataclass(frozen=True)
class _Links:
    """The off-diagonal links of one matrix in CSR order: ``rows`` receive from ``cols``;
    agent l's links are ``indptr[l]:indptr[l + 1]``."""

    index: int
    rows: NDArray[np.intp]
    cols: NDArray[np.intp]
    indptr: NDArray[np.intp]
    degree: NDArray[np.intp]


def _subset(links: _Links, keep: NDArray[np.bool_]) -> _Links:
    """The links marked ``keep``, still in CSR order."""
    counts = np.bincount(links.rows[keep], minlength=links.indptr.size - 1)
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.intp)
    return _Links(links.index, links.rows[keep], links.cols[keep], indptr, counts)
