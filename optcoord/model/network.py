"""Sensing/communication topologies and switching sequences (report Section 3.2, (6)).

Conventions (docs/problem-files.md): ``S[i, j] = 1`` means agent i receives information from
agent j, and ``S[i, i] = 1`` always.  The edge of the information graph points ``j -> i``.
Neighbour sets ``N_i`` exclude i itself.  The Laplacian is ``L = diag(sum_j S[i, j]) - S``
(the self-loops cancel) and the leader pinning matrix is ``B = diag(b_i0)``.

Matrices are held as ``scipy.sparse.csr_array`` of ``int8`` so that networks of 10^4 agents
cost memory in their links, not in N^2.  Every public function accepts dense arrays, nested
lists or any scipy.sparse matrix.

A switching sequence holds ``S(t_k)`` on ``[t_k, t_{k+1})`` with dwell ``t_{k+1} - t_k`` taken
from ``dwell`` (one number, or one per matrix).  A periodic sequence repeats its list forever;
a finite one holds its last matrix after the list ends (the report's footnote to Theorem 1:
a topology that becomes fixed is the special case of a switching one).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from optcoord import limits
from optcoord.errors import DimensionError, TopologyError

__all__ = [
    "SwitchingSequence",
    "Topology",
    "as_topology",
    "delay_matrix",
    "pinning",
    "range_topology",
    "union",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


def _to_csr(matrix: Any, name: str) -> sp.csr_array:
    """Convert ``matrix`` to a canonical int8 CSR array after checking it is a valid S."""
    if sp.issparse(matrix):
        csr = sp.csr_array(matrix, dtype=np.float64)
        csr.eliminate_zeros()
        values = csr.data
        shape = csr.shape
    else:
        try:
            dense = np.asarray(matrix, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise TopologyError(
                f"{name}: expected a matrix of zeros and ones, got {matrix!r}"
            ) from exc
        if dense.ndim != 2:
            raise DimensionError(f"{name}: expected a square 2-D matrix, got shape {dense.shape}")
        values = dense.ravel()
        shape = dense.shape
        csr = sp.csr_array(dense)
    if shape[0] != shape[1] or shape[0] == 0:
        raise DimensionError(f"{name}: expected a non-empty square matrix, got shape {shape}")
    if not np.all(np.isfinite(values)):
        raise TopologyError(f"{name}: entries must be 0 or 1, found NaN or infinity")
    bad = (values != 0) & (values != 1)
    if np.any(bad):
        raise TopologyError(f"{name}: entries must be 0 or 1, found {values[bad][0]:g}")
    diagonal = csr.diagonal()
    missing = np.flatnonzero(diagonal != 1)
    if missing.size:
        i = int(missing[0])
        raise TopologyError(
            f"{name}: S[{i}][{i}] must be 1 (every agent knows its own state), got {diagonal[i]:g}"
        )
    out = sp.csr_array(csr, dtype=np.int8)
    out.sum_duplicates()
    out.sort_indices()
    return out


@dataclass(frozen=True, eq=False)
class Topology:
    """One sensing/communication matrix S (report (6)), validated.

    Parameters
    ----------
    matrix : (N, N) array_like or scipy.sparse matrix
        Zeros and ones with unit diagonal; ``matrix[i, j] = 1`` when agent i receives from j.

    Examples
    --------
    >>> t = Topology([[1, 0, 0], [1, 1, 0], [0, 0, 1]])
    >>> t.n_agents, t.neighbours(1).tolist()
    (3, [0])
    """

    matrix: sp.csr_array

    def __init__(self, matrix: Any, *, name: str = "S") -> None:
        object.__setattr__(self, "matrix", _to_csr(matrix, name))

    @classmethod
    def from_edges(cls, n_agents: int, edges: ArrayLike, *, name: str = "S") -> Topology:
        """Build S from its off-diagonal links: an (E, 2) array of ``(i, j)`` with ``S[i, j] = 1``.

        The diagonal is set to one; repeated pairs collapse to one link.
        """
        if isinstance(n_agents, bool) or int(n_agents) != n_agents or n_agents < 1:
            raise DimensionError(f"{name}: the number of agents must be a positive integer")
        pairs = np.asarray(edges, dtype=np.float64)
        if pairs.size == 0:
            pairs = np.empty((0, 2))
        if pairs.ndim != 2 or pairs.shape[1] != 2:
            raise DimensionError(f"{name}: edges must be [i, j] pairs, got shape {pairs.shape}")
        if pairs.size and (
            not np.all(np.isfinite(pairs))
            or np.any(pairs != np.round(pairs))
            or pairs.min() < 0
            or pairs.max() >= n_agents
        ):
            raise DimensionError(f"{name}: edge endpoints must be integers in 0..{n_agents - 1}")
        n = int(n_agents)
        rows = np.concatenate([np.arange(n), pairs[:, 0].astype(np.intp)])
        cols = np.concatenate([np.arange(n), pairs[:, 1].astype(np.intp)])
        csr = sp.csr_array((np.ones(rows.size, dtype=np.int32), (rows, cols)), shape=(n, n))
        csr.sum_duplicates()
        csr.data = np.minimum(csr.data, 1)
        return cls(csr, name=name)

    @property
    def n_agents(self) -> int:
        """Number of agents N."""
        return int(self.matrix.shape[0])

    def neighbours(self, i: int) -> IntArray:
        """Indices j != i with ``S[i, j] = 1``: the agents i receives from (N_i)."""
        start, stop = self.matrix.indptr[i], self.matrix.indptr[i + 1]
        cols = self.matrix.indices[start:stop]
        return np.asarray(cols[cols != i], dtype=np.intp)

    def edges(self) -> IntArray:
        """The off-diagonal links as an (E, 2) array of ``(i, j)`` with ``S[i, j] = 1``."""
        coo = self.matrix.tocoo()
        keep = coo.row != coo.col
        return np.column_stack([coo.row[keep], coo.col[keep]]).astype(np.intp)

    def laplacian(self) -> sp.csr_array:
        """``L = diag(sum_j S[i, j]) - S``; the unit diagonal of S cancels."""
        s = sp.csr_array(self.matrix, dtype=np.float64)
        degree = np.asarray(s.sum(axis=1)).ravel()
        return sp.csr_array(sp.diags_array(degree) - s)

    def to_dense(self) -> NDArray[np.int8]:
        """S as a dense (N, N) int8 array."""
        return np.asarray(self.matrix.toarray(), dtype=np.int8)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Topology):
            return NotImplemented
        return self.matrix.shape == other.matrix.shape and (self.matrix != other.matrix).nnz == 0

    def __repr__(self) -> str:
        return f"Topology(n_agents={self.n_agents}, links={self.matrix.nnz - self.n_agents})"


def as_topology(matrix: Topology | Any, *, name: str = "S") -> Topology:
    """Return ``matrix`` as a :class:`Topology`, validating it unless it already is one."""
    return matrix if isinstance(matrix, Topology) else Topology(matrix, name=name)


def union(matrices: Sequence[Topology | Any]) -> Topology:
    """Bitwise union (logical or) of matrices of equal size (report Section 4.1)."""
    if len(matrices) == 0:
        raise DimensionError("union: needs at least one matrix")
    tops = [as_topology(m, name=f"S[{k}]") for k, m in enumerate(matrices)]
    _check_sizes(tops)
    total = tops[0].matrix.astype(np.int32)
    for t in tops[1:]:
        total = total + t.matrix
    out = sp.csr_array(total)
    out.data = np.minimum(out.data, 1)
    return Topology(out)


def _check_sizes(tops: Sequence[Topology]) -> None:
    sizes = {t.n_agents for t in tops}
    if len(sizes) > 1:
        first = tops[0].n_agents
        bad = next(k for k, t in enumerate(tops) if t.n_agents != first)
        raise DimensionError(
            f"S[{bad}]: every matrix of a sequence must have the same size; S[0] is "
            f"{first} x {first}, S[{bad}] is {tops[bad].n_agents} x {tops[bad].n_agents}"
        )


def pinning(leader: ArrayLike, n_agents: int | None = None) -> FloatArray:
    """Leader pinning matrix ``B = diag(b_i0)`` from the gains ``b_i0 >= 0``.

    Parameters
    ----------
    leader : (N,) array_like
        ``b_i0 > 0`` when agent i sees the leader x_0.
    n_agents : int, optional
        Expected N; a mismatch is a :class:`~optcoord.errors.DimensionError`.
    """
    b = np.asarray(leader, dtype=np.float64)
    if b.ndim != 1 or (n_agents is not None and b.size != n_agents):
        expected = f"({n_agents},)" if n_agents is not None else "(N,)"
        raise DimensionError(f"leader: expected shape {expected}, got {b.shape}")
    if not np.all(np.isfinite(b)) or np.any(b < 0):
        raise TopologyError("leader: pinning gains b_i0 must be finite and >= 0")
    return np.diag(b)


def delay_matrix(delay: ArrayLike, n_agents: int) -> FloatArray:
    """Per-link delays ``tau_lj`` (report (16)) as an (N, N) array with zero diagonal.

    A scalar applies to every link.  An agent reads its own state without delay, so a matrix
    with a nonzero diagonal is rejected.
    """
    tau = np.asarray(delay, dtype=np.float64)
    if tau.ndim == 0:
        out = np.full((n_agents, n_agents), float(tau))
        np.fill_diagonal(out, 0.0)
    elif tau.shape == (n_agents, n_agents):
        out = tau.copy()
        nonzero = np.flatnonzero(np.diag(out) != 0)
        if nonzero.size:
            i = int(nonzero[0])
            raise TopologyError(
                f"delay[{i}][{i}] must be 0: an agent reads its own state undelayed"
            )
    else:
        raise DimensionError(
            f"delay: expected one number or a {n_agents} x {n_agents} matrix, got shape {tau.shape}"
        )
    if not np.all(np.isfinite(out)) or np.any(out < 0):
        raise TopologyError("delay: delays tau_lj must be finite and >= 0 seconds")
    return out


@dataclass(frozen=True, eq=False)
class SwitchingSequence:
    """A switching sequence ``S(t_k)`` with dwell times and delays (report (6), (16)).

    Parameters
    ----------
    matrices : sequence of K (N, N) matrices
        Each validated as a :class:`Topology`; all of one size.
    dwell : float or (K,) array_like
        Seconds each matrix stays in force, ``t_{k+1} - t_k``; one number for all.
    periodic : bool
        Repeat the list forever; otherwise the last matrix holds after the list ends.
    delay : float or (N, N) array_like
        Per-link transmission delays ``tau_lj >= 0`` (zero diagonal).
    dwell_lower, dwell_upper : float, optional
        The bounds ``c_lower <= t_{k+1} - t_k <= c_upper``; validated against ``dwell`` when
        given.  ``dwell_upper`` defaults to the largest dwell, ``dwell_lower`` to the smallest.
    t0 : float
        The first switching instant.
    """

    matrices: tuple[Topology, ...]
    dwell: FloatArray
    periodic: bool = False
    delay_given: float | FloatArray = 0.0
    dwell_lower: float = 0.0
    dwell_upper: float = 0.0
    t0: float = 0.0

    def __init__(
        self,
        matrices: Sequence[Topology | Any],
        dwell: ArrayLike = 1.0,
        *,
        periodic: bool = False,
        delay: ArrayLike = 0.0,
        dwell_lower: float | None = None,
        dwell_upper: float | None = None,
        t0: float = 0.0,
    ) -> None:
        if len(matrices) == 0:
            raise DimensionError("matrices: a switching sequence needs at least one matrix")
        tops = tuple(as_topology(m, name=f"S[{k}]") for k, m in enumerate(matrices))
        _check_sizes(tops)
        dwells = _dwell_array(dwell, len(tops))
        lower = float(dwells.min()) if dwell_lower is None else float(dwell_lower)
        upper = float(dwells.max()) if dwell_upper is None else float(dwell_upper)
        if not (np.isfinite(lower) and np.isfinite(upper) and 0 < lower <= upper):
            raise TopologyError(
                f"dwell_lower/dwell_upper: need 0 < dwell_lower <= dwell_upper < inf, "
                f"got {lower:g} and {upper:g}"
            )
        outside = np.flatnonzero((dwells < lower) | (dwells > upper))
        if outside.size:
            k = int(outside[0])
            raise TopologyError(
                f"dwell[{k}] = {dwells[k]:g} s lies outside [dwell_lower, dwell_upper] = "
                f"[{lower:g}, {upper:g}]"
            )
        if not np.isfinite(t0) or t0 < 0:
            raise TopologyError(
                f"t0: the first switching instant must be finite and >= 0, got {t0}"
            )
        object.__setattr__(self, "matrices", tops)
        object.__setattr__(self, "dwell", dwells)
        object.__setattr__(self, "periodic", bool(periodic))
        object.__setattr__(self, "delay_given", _delay_given(delay, tops[0].n_agents))
        object.__setattr__(self, "dwell_lower", lower)
        object.__setattr__(self, "dwell_upper", upper)
        object.__setattr__(self, "t0", float(t0))

    def sparse_matrices(self) -> list[sp.csr_array]:
        """The matrices S(t_k) of one pass of the list as CSR arrays: the plain data that
        :func:`verify.completeness.check_sequence` takes."""
        return [t.matrix for t in self.matrices]

    @property
    def n_agents(self) -> int:
        """Number of agents N."""
        return self.matrices[0].n_agents

    @property
    def delay(self) -> FloatArray:
        """The per-link delays tau_lj as a dense (N, N) array (zero diagonal).

        Built on first use (a scalar delay is kept as one number, so a network given by
        ``edges`` never holds an N x N array unless a dense consumer asks for it); refused with
        :class:`~optcoord.errors.LimitError` above the ``dense_agents`` limit.
        """
        cached = self.__dict__.get("_delay_dense")
        if cached is None:
            n = self.n_agents
            limits.require("dense_agents", n, "agents for an N x N delay matrix")
            cached = delay_matrix(self.delay_given, n)
            object.__setattr__(self, "_delay_dense", cached)
        return np.asarray(cached)

    def link_delays(self, rows: ArrayLike, cols: ArrayLike) -> FloatArray:
        """``tau_lj`` on the links ``(rows[e], cols[e])``, without building an N x N array
        (0 where ``l = j``: an agent reads itself undelayed)."""
        r, c = np.asarray(rows, dtype=np.intp), np.asarray(cols, dtype=np.intp)
        given = self.delay_given
        values = np.full(r.shape, float(given)) if np.ndim(given) == 0 else np.asarray(given)[r, c]
        return np.where(r == c, 0.0, values).astype(np.float64)

    @property
    def delay_bound(self) -> float:
        """The delay bound r = max tau_lj (report (16))."""
        given = self.delay_given
        if np.ndim(given) == 0:
            return float(given) if self.n_agents > 1 else 0.0
        return float(np.max(given)) if np.size(given) else 0.0

    def __len__(self) -> int:
        return len(self.matrices)

    def index_at_instant(self, k: int) -> int:
        """Index into ``matrices`` of ``S(t_k)``."""
        if k < 0:
            raise DimensionError(f"switching instant index must be >= 0, got {k}")
        if self.periodic:
            return k % len(self.matrices)
        return min(k, len(self.matrices) - 1)

    def switching_times(self, horizon: float) -> FloatArray:
        """The instants ``t_k`` with ``t0 <= t_k < horizon``.

        For a finite sequence the list ends after its K instants; the last matrix then holds.
        """
        if not np.isfinite(horizon) or horizon < 0:
            raise TopologyError(f"horizon must be finite and >= 0 seconds, got {horizon}")
        if horizon <= self.t0:
            return np.empty(0)
        starts = self.t0 + np.concatenate([[0.0], np.cumsum(self.dwell)[:-1]])
        if not self.periodic:
            return starts[starts < horizon]
        period = float(self.dwell.sum())
        limits.require("horizon", horizon, "horizon (seconds)")
        periods = float(np.ceil((horizon - self.t0) / period))  # inf past the float range
        limits.require(
            "instants", periods * len(self.matrices), f"switching instants before t = {horizon:g} s"
        )
        repeats = int(periods)
        times = (starts[None, :] + period * np.arange(repeats)[:, None]).ravel()
        return times[times < horizon]

    def index_at_time(self, t: float) -> int:
        """Index into ``matrices`` of the matrix in force at time t (``S(t) = S(t_k)``)."""
        if not np.isfinite(t) or t < self.t0:
            raise TopologyError(f"time must be finite and >= t0 = {self.t0:g}, got {t}")
        edges = np.cumsum(self.dwell)
        local = t - self.t0
        if self.periodic:
            local = local % float(edges[-1])
        # an instant within rounding of a switch belongs to the matrix that starts there
        local += 1e-9 * float(self.dwell.min())
        if self.periodic and local >= edges[-1]:
            local -= float(edges[-1])
        k = int(np.searchsorted(edges, local, side="right"))
        return min(k, len(self.matrices) - 1)

    def window_union(self, start: int, length: int) -> Topology:
        """Union of ``length`` consecutive matrices from instant ``start`` (cyclic if periodic)."""
        idx = [self.index_at_instant(start + w) for w in range(length)]
        return union([self.matrices[i] for i in idx])


def _delay_given(delay: ArrayLike, n_agents: int) -> float | FloatArray:
    """A scalar delay kept as one validated number; a matrix validated as by
    :func:`delay_matrix`."""
    tau = np.asarray(delay, dtype=np.float64)
    if tau.ndim == 0:
        value = float(tau)
        if not np.isfinite(value) or value < 0:
            raise TopologyError("delay: delays tau_lj must be finite and >= 0 seconds")
        return value
    return delay_matrix(tau, n_agents)


def _dwell_array(dwell: ArrayLike, k: int) -> FloatArray:
    d = np.asarray(dwell, dtype=np.float64)
    if d.ndim == 0:
        d = np.full(k, float(d))
    elif d.shape != (k,):
        raise DimensionError(
            f"dwell: expected one number or {k} numbers (one per matrix), got shape {d.shape}"
        )
    tiny = np.finfo(np.float64).tiny  # a subnormal time has lost its precision
    if not np.all(np.isfinite(d)) or np.any(d < tiny):
        bad = int(np.flatnonzero(~np.isfinite(d) | (d < tiny))[0])
        raise TopologyError(
            f"dwell[{bad}]: dwell times must be finite and at least {tiny:.3g} seconds, "
            f"got {d[bad]:g}"
        )
    return d


def range_topology(positions: ArrayLike, comm_range: float) -> Topology:
    """The symmetric topology of agents within communication range r_c of each other.

    ``S[i, j] = 1`` iff ``||p_i - p_j|| <= r_c`` (deployment paper, N_i = {j : d_ij <= r_c}).

    Parameters
    ----------
    positions : (N, d) array_like
        Agent positions.
    comm_range : float
        The communication range r_c >= 0.
    """
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 2 or p.shape[0] == 0:
        raise DimensionError(f"positions: expected shape (N, d), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise DimensionError("positions: must be finite")
    if not np.isfinite(comm_range) or comm_range < 0:
        raise TopologyError(f"comm_range: must be finite and >= 0, got {comm_range}")
    from scipy.spatial import cKDTree  # here, not at start-up: only range graphs need it

    pairs = cKDTree(p).query_pairs(r=float(comm_range), output_type="ndarray")
    both = np.concatenate([pairs, pairs[:, ::-1]]) if pairs.size else np.empty((0, 2), np.intp)
    return Topology.from_edges(p.shape[0], both)
