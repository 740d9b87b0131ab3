"""The gains of one switching instant (:class:`GainResult`) and their statuses."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from optcoord.results import Result

__all__ = ["INACCURATE", "INFEASIBLE", "OPTIMAL", "SOLVER_ERROR", "STATUSES", "GainResult"]

FloatArray = NDArray[np.float64]

STATUSES = ("optimal", "inaccurate", "infeasible", "solver_error")
"""Statuses of a :class:`GainResult`; only ``optimal`` is a success."""
OPTIMAL, INACCURATE, INFEASIBLE, SOLVER_ERROR = STATUSES


@dataclass(frozen=True, eq=False)
class GainResult(Result):
    """Gains at one switching instant.

    Attributes
    ----------
    status, success, message
        ``status`` in :data:`STATUSES`; ``success`` only for ``optimal``
        (:class:`~optcoord.results.Result`).
    instant : int
        k of t_k.
    time : float
        t_k.
    matrix : (N, N) ndarray, or None
        The gains as given (None for gains on the links alone: see ``alpha``).
    alpha : (N, N) ndarray, or CSR array
        ``alpha[l, j]`` on the links of S(t_k), zero elsewhere: ``matrix``, or a CSR array
        holding exactly the links from
        :meth:`~optcoord.consensus.gains.GainSynthesizer.synthesize_links`, built on first
        access.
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
    ``GainResult(status, success, message, instant, time, matrix, bound, budget, cases)``.
    """

    instant: int
    time: float
    matrix: Any = field(repr=False)
    bound: FloatArray = field(repr=False)
    budget: FloatArray = field(repr=False)
    cases: NDArray[np.int8] = field(repr=False)
    agent: int | None = None
    link_alpha: FloatArray | None = field(default=None, repr=False)
    pattern: tuple[int, NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]] | None = field(
        default=None, repr=False
    )

    STATUSES: ClassVar[tuple[str, ...]] = STATUSES
    SUCCESSES: ClassVar[frozenset[str] | None] = frozenset({OPTIMAL})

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
        return cls(matrix=None, link_alpha=link_alpha, pattern=(n, *links), **fields)

    def with_matrix(self, matrix: FloatArray) -> GainResult:
        """The same result with its gains as the dense ``matrix`` (no longer on links)."""
        return replace(self, matrix=matrix, pattern=None)

    @cached_property
    def alpha(self) -> Any:
        if self.matrix is not None or self.pattern is None:
            return self.matrix
        n, _, cols, indptr = self.pattern
        return sp.csr_array((self.link_alpha, cols, indptr), shape=(n, n))

    def links(self) -> tuple[NDArray[np.intp], NDArray[np.intp], FloatArray] | None:
        """``(rows, cols, link_alpha)`` of a result from links (CSR order), else None."""
        if self.pattern is None or self.link_alpha is None:
            return None
        return self.pattern[1], self.pattern[2], self.link_alpha
