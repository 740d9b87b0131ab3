"""The gains held on one switching interval, as links (report (12), (16)).

The simulator reads ``alpha`` on ``[t_k, t_{k+1})`` only through its positive entries: a
:class:`HeldGains` lists them with their delays, so an interval costs O(links) whatever N.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from optcoord.errors import DimensionError
from optcoord.model.network import SwitchingSequence

__all__ = ["HeldGains", "held_gains", "held_links"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class HeldGains:
    """The gains in force on one interval as links: ``recv[e]`` listens to ``send[e]`` with
    gain ``gain[e] > 0`` and delay ``tau[e]``; memory O(links), never N x N."""

    n: int
    recv: NDArray[np.intp]
    send: NDArray[np.intp]
    gain: FloatArray
    tau: FloatArray
    keys: NDArray[np.int64]  # recv * n + send, sorted (the links are in that order)
    delayed: NDArray[np.bool_]  # tau > 0
    any_delayed: bool

    def undelayed_gain_of(self, rows: NDArray[np.intp], cols: NDArray[np.intp]) -> FloatArray:
        """``alpha[rows[i], cols[i]]`` where that link has no delay, else 0: the gains that
        share an undelayed contact surface ``x_l = x_j``."""
        want = rows.astype(np.int64) * self.n + cols
        if self.keys.size == 0:
            return np.zeros(want.shape)
        at = np.minimum(np.searchsorted(self.keys, want), self.keys.size - 1)
        return np.where((self.keys[at] == want) & (self.tau[at] == 0), self.gain[at], 0.0)

    @property
    def own_speed(self) -> float:
        """The largest total gain of an agent: a bound on its speed."""
        return float(np.bincount(self.recv, weights=self.gain, minlength=self.n).max(initial=0.0))


def held_gains(alpha: Any, sequence: SwitchingSequence) -> HeldGains:
    """The positive off-diagonal gains of ``alpha`` (dense (N, N) or scipy.sparse) as links.

    A diagonal gain multiplies ``sgn(x_l - x_l) = 0`` and is left out."""
    n = sequence.n_agents
    if np.shape(alpha) != (n, n):
        raise DimensionError(f"alpha: expected shape ({n}, {n}), got {np.shape(alpha)}")
    if sp.issparse(alpha):
        coo = sp.coo_array(alpha)
        coo.sum_duplicates()
        rows, cols, vals = coo.row, coo.col, np.asarray(coo.data, dtype=np.float64)
    else:
        dense = np.asarray(alpha, dtype=np.float64)
        rows, cols = np.nonzero(dense)
        vals = dense[rows, cols]
    return held_links(rows, cols, vals, sequence)


def held_links(
    rows: NDArray[np.intp], cols: NDArray[np.intp], vals: FloatArray, sequence: SwitchingSequence
) -> HeldGains:
    """:func:`held_gains` of gains given on links ``rows[e]`` <- ``cols[e]`` (any order; the
    CSR order of :meth:`~optcoord.consensus.gains.GainSynthesizer.synthesize_links` is kept
    without a sort)."""
    n = sequence.n_agents
    keep = (vals > 0) & (rows != cols)
    rows, cols, vals = rows[keep].astype(np.intp), cols[keep].astype(np.intp), vals[keep]
    keys = rows.astype(np.int64) * n + cols
    if keys.size > 1 and not np.all(keys[1:] > keys[:-1]):
        order = np.argsort(keys, kind="stable")
        rows, cols, vals, keys = rows[order], cols[order], vals[order], keys[order]
    tau = sequence.link_delays(rows, cols)
    delayed = tau > 0
    return HeldGains(n, rows, cols, vals, tau, keys, delayed, bool(delayed.any()))
