"""The gains of one switching instant (:class:`GainResult`) and their statuses."""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = ["INACCURATE", "INFEASIBLE", "OPTIMAL", "SOLVER_ERROR", "STATUSES", "GainResult"]

FloatArray = NDArray[np.float64]

OPTIMAL, INACCURATE, INFEASIBLE, SOLVER_ERROR = (
    "optimal",
    "inaccurate",
    "infeasible",
    "solver_error",
)
STATUSES = (OPTIMAL, INACCURATE, INFEASIBLE, SOLVER_ERROR)
"""Statuses of a :class:`GainResult`; only ``optimal`` is a success."""


class GainResult:
    """Gains at one switching instant.

    Attributes
    ----------
    status, success, message
        ``status`` in :data:`STATUSES`; ``success`` only for ``optimal``.
    instant : int
        k of t_k.
    time : float
        t_k.
    alpha : (N, N) ndarray, or CSR array
        ``alpha[l, j]`` on the links of S(t_k), zero elsewhere (a CSR array holding exactly
        the links from :meth:`~optcoord.consensus.gains.GainSynthesizer.synthesize_links`, built on
        first access).
    bound : (N,) ndarray
        B_l (inf: case 1 in every coordinate).
    budget : (N,) ndarray
        The total each agent may use: ``min((1 - margin) B_l, u_max)`` or the case-1 value.
    cases : (N, n) int8 ndarray
        Case per agent and coordinate.
    agent : int or None
        The first infeasible agent, when infeasible.
    link_alpha : (E,) ndarray or None
        From :meth:`~optcoord.consensus.gains.GainSynthesizer.synthesize_links`: the gains of the
        links of S(t_k) in CSR order (the data of ``alpha``); None for gains given as a matrix.

    Notes
    -----
    A gain rule of the simulator may build one from a matrix:
    ``GainResult(status, success, message, instant, time, alpha, bound, budget, cases)``.
    """

    def __init__(
        self,
        status: str,
        success: bool,
        message: str,
        instant: int,
        time: float,
        alpha: Any,
        bound: FloatArray,
        budget: FloatArray,
        cases: NDArray[np.int8],
        agent: int | None = None,
    ) -> None:
        self.status, self.success, self.message = status, success, message
        self.instant, self.time = instant, time
        self.bound, self.budget, self.cases, self.agent = bound, budget, cases, agent
        self._alpha = alpha
        self.link_alpha: FloatArray | None = None
        self._pattern: tuple[int, NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]] | None
        self._pattern = None

    @classmethod
    def on_links(
        cls,
        link_alpha: FloatArray,
        n: int,
        links: tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]],
        **fields: Any,
    ) -> GainResult:
        """A result holding the gains of the links ``(rows, cols, indptr)`` (CSR order) alone;
        the sparse matrix ``alpha`` is built only when it is asked for."""
        result = cls(alpha=None, **fields)
        result.link_alpha, result._pattern = link_alpha, (n, *links)
        return result

    @property
    def alpha(self) -> Any:
        if self._alpha is None and self._pattern is not None:
            n, _, cols, indptr = self._pattern
            self._alpha = sp.csr_array((self.link_alpha, cols, indptr), shape=(n, n))
        return self._alpha

    def links(self) -> tuple[NDArray[np.intp], NDArray[np.intp], FloatArray] | None:
        """``(rows, cols, link_alpha)`` of a result from links (CSR order), else None."""
        if self._pattern is None or self.link_alpha is None:
            return None
        return self._pattern[1], self._pattern[2], self.link_alpha

    def __repr__(self) -> str:
        return (
            f"GainResult(status={self.status!r}, instant={self.instant}, time={self.time:g}, "
            f"message={self.message!r})"
        )
