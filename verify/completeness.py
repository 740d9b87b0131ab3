"""Sequential completeness of sensing/communication matrices (report Definitions 2-3, Sec. 4.1).

A matrix S is *complete* when, in its lower-triangular canonical form, every block row after the
first has a nonzero block to its left (approximate-PI paper, Definition 2.1).  The canonical form
permutes the agents so that the diagonal blocks are the strongly connected components of the
information graph (edge ``j -> i`` when ``S[i, j] = 1``) in an order where every block receives
only from blocks before it.  S is complete exactly when the information graph has a spanning
tree, that is when a single block receives from no other: the *root block*, from which every
agent can be reached.

A sequence ``{S(t_k)}`` is sequentially complete (Definition 3) when it contains an infinite
subsequence whose unions are lower-triangularly complete.  This module decides:

* ``periodic=True`` and no window: exactly, as completeness of the union of one period (every
  period contains the same matrices, so a complete subsequence exists iff that union is complete);
* a ``window`` W: *uniform* completeness, the assumption of Theorem 1 - the union of every W
  consecutive matrices (every start position; cyclically for a periodic list) is complete;
* a finite list without a window: completeness of the union of the whole list.

The strongly connected components come from ``scipy.sparse.csgraph``; nothing here loops over
agents in Python except the fallback topological sort, which runs only when scipy's component
labels are not already in topological order (they are checked on every call).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import breadth_first_order, connected_components

from verify.inputs import InvalidInput, sensing_matrices, sensing_matrix
from verify.verdict import Verdict

__all__ = [
    "CONDITION",
    "CanonicalForm",
    "canonical_form",
    "check_matrix",
    "check_sequence",
    "minimal_complete_subsequence",
]

CONDITION = "sequential completeness"

IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class CanonicalForm:
    """Lower-triangular canonical form of one matrix.

    Attributes
    ----------
    permutation : (N,) int ndarray
        Agents in canonical order: ``S[np.ix_(p, p)]`` is block lower triangular.
    block_sizes : (B,) int ndarray
        Sizes of the diagonal blocks; block b holds ``permutation[offsets[b]:offsets[b + 1]]``.
    block_of : (N,) int ndarray
        ``block_of[i]`` is the block (in canonical order) of agent i.
    receives : (B,) bool ndarray
        Whether block b has a nonzero block to its left (receives from another block).
    """

    permutation: IntArray
    block_sizes: IntArray
    block_of: IntArray
    receives: NDArray[np.bool_]

    @property
    def n_blocks(self) -> int:
        """Number of diagonal blocks (strongly connected components)."""
        return int(self.block_sizes.size)

    @property
    def blocks(self) -> list[IntArray]:
        """The agents of each block, in canonical order."""
        offsets = np.concatenate([[0], np.cumsum(self.block_sizes)])
        return [self.permutation[offsets[b] : offsets[b + 1]] for b in range(self.n_blocks)]

    @property
    def complete(self) -> bool:
        """Every block row after the first has a nonzero block to its left."""
        return bool(np.all(self.receives[1:]))

    @property
    def source_groups(self) -> list[IntArray]:
        """The groups of agents that receive from nobody outside their group."""
        blocks = self.blocks
        return [blocks[b] for b in np.flatnonzero(~self.receives)]

    @property
    def root_block(self) -> IntArray | None:
        """The agents every agent can be reached from, or None when S is not complete."""
        return self.blocks[0] if self.complete else None

    def permuted(self, matrix: Any) -> NDArray[np.int8]:
        """``matrix`` in canonical order (dense), block lower triangular."""
        dense = sensing_matrix(matrix).toarray()
        return dense[np.ix_(self.permutation, self.permutation)]


def _topological_labels(n_comp: int, labels: IntArray, src: IntArray, dst: IntArray) -> IntArray:
    """Relabel components so that every inter-component edge src -> dst has src < dst.

    Kahn's algorithm on the condensation, smallest label first.  Used only when scipy's labels
    are not already topological.
    """
    order_out: list[list[int]] = [[] for _ in range(n_comp)]
    indegree = np.zeros(n_comp, dtype=np.intp)
    pairs = (
        np.unique(np.column_stack([src, dst]), axis=0) if src.size else np.empty((0, 2), np.intp)
    )
    for a, b in pairs:
        order_out[int(a)].append(int(b))
        indegree[b] += 1
    ready = deque(int(c) for c in np.flatnonzero(indegree == 0))
    new = np.empty(n_comp, dtype=np.intp)
    position = 0
    while ready:
        c = ready.popleft()
        new[c] = position
        position += 1
        for d in order_out[c]:
            indegree[d] -= 1
            if indegree[d] == 0:
                ready.append(d)
    return np.asarray(new[labels], dtype=np.intp)


def _canonical(csr: sp.csr_array, *, trust_scipy_order: bool = True) -> CanonicalForm:
    """Canonical form of a validated CSR matrix (nonzero pattern = links)."""
    n_comp, labels = connected_components(csr, directed=True, connection="strong")
    labels = labels.astype(np.intp)
    row_label = np.repeat(labels, np.diff(csr.indptr))  # the receiver's, link by link
    col_label = labels[csr.indices]  # the sender's
    inter = row_label != col_label
    sender, receiver = col_label[inter], row_label[inter]
    # scipy labels components in completion order of its depth-first search on the graph
    # i -> j (i depends on j): a sender's component completes first.  Checked, never assumed.
    if not (trust_scipy_order and np.all(sender < receiver)):
        labels = _topological_labels(n_comp, labels, sender, receiver)
        sender, receiver = labels[csr.indices[inter]], np.repeat(labels, np.diff(csr.indptr))[inter]
    receives = np.zeros(n_comp, dtype=bool)
    receives[receiver] = True
    permutation = np.argsort(labels, kind="stable").astype(np.intp)
    return CanonicalForm(
        permutation=permutation,
        block_sizes=np.bincount(labels, minlength=n_comp).astype(np.intp),
        block_of=labels,
        receives=receives,
    )


def canonical_form(matrix: Any) -> CanonicalForm:
    """Lower-triangular canonical form of one sensing/communication matrix.

    Parameters
    ----------
    matrix : (N, N) array_like or scipy.sparse matrix
        A valid S (zeros and ones, unit diagonal).

    Examples
    --------
    >>> cf = canonical_form([[1, 1, 0], [1, 1, 0], [1, 0, 1]])   # the union of report (7)
    >>> [b.tolist() for b in cf.blocks], cf.complete
    ([[0, 1], [2]], True)
    """
    return _canonical(sensing_matrix(matrix))


def _spanning_tree(csr: sp.csr_array, root: int) -> tuple[IntArray, IntArray]:
    """BFS tree of the information graph from ``root``: arrays (sender, receiver) of its edges."""
    info_graph = sp.csr_array(csr.T)  # edge j -> i when S[i, j] = 1
    _, predecessors = breadth_first_order(info_graph, root, directed=True, return_predecessors=True)
    receivers = np.flatnonzero(predecessors >= 0).astype(np.intp)
    return predecessors[receivers].astype(np.intp), receivers


class _LinkIndex:
    """Sorted link keys ``i * N + j`` of each matrix, to find which matrix holds a link."""

    def __init__(self, tops: Sequence[sp.csr_array]) -> None:
        self._tops = tops
        self._keys: dict[int, NDArray[np.int64]] = {}

    def keys(self, k: int) -> NDArray[np.int64]:
        if k not in self._keys:
            m = self._tops[k]
            n = np.int64(m.shape[0])
            rows = np.repeat(np.arange(m.shape[0], dtype=np.int64), np.diff(m.indptr))
            self._keys[k] = rows * n + m.indices.astype(np.int64)  # sorted: canonical CSR
        return self._keys[k]

    def first_holder(
        self, receivers: IntArray, senders: IntArray, window: Sequence[int]
    ) -> IntArray:
        """For each link sender -> receiver, the first matrix index in ``window`` holding it."""
        n = np.int64(self._tops[0].shape[0])
        query = receivers.astype(np.int64) * n + senders.astype(np.int64)
        holder = np.full(query.size, -1, dtype=np.intp)
        for k in dict.fromkeys(window):  # each index once, in window order
            todo = np.flatnonzero(holder < 0)
            if todo.size == 0:
                break
            keys = self.keys(k)
            pos = np.searchsorted(keys, query[todo])
            found = pos < keys.size
            found[found] = keys[pos[found]] == query[todo][found]
            holder[todo[found]] = k
        return holder


def _windows(k: int, window: int | None, periodic: bool) -> tuple[str, int, list[int]]:
    """Mode, window length and start positions."""
    if window is None:
        return ("periodic" if periodic else "union"), k, [0]
    if isinstance(window, bool) or int(window) != window or window < 1:
        raise InvalidInput(f"window: expected a positive integer, got {window!r}")
    w = int(window)
    if periodic and w >= k:  # every such window holds the whole period: one union to check
        return "window", k, [0]
    if periodic:
        return "window", w, list(range(k))
    if w > k:
        raise InvalidInput(f"window: {w} is longer than the sequence of {k} matrices")
    return "window", w, list(range(k - w + 1))


def check_matrix(matrix: Any) -> Verdict:
    """Completeness of one matrix (a fixed topology); see :func:`check_sequence`."""
    return check_sequence([matrix])


def check_sequence(
    matrices: Any,
    window: int | None = None,
    periodic: bool = False,
    *,
    witness: bool = True,
) -> Verdict:
    """Decide sequential completeness of a matrix sequence (report Definitions 2-3).

    Parameters
    ----------
    matrices : sequence of (N, N) array_like or scipy.sparse matrices, or (K, N, N) ndarray
        Dense arrays, nested lists or scipy.sparse matrices, each a valid S.
    window : int, optional
        Check uniform completeness: the union of every ``window`` consecutive matrices
        (cyclically when periodic) must be complete.  For a periodic list of K matrices a
        window ``W >= K`` holds every matrix of the period, so it is checked as the single
        window of K (the witness's ``window`` is then K): the cost does not grow with W.
    periodic : bool, optional
        The list repeats forever.
    witness : bool
        Build the witness (root block, labelled spanning tree and permutation per window).

    Returns
    -------
    Verdict
        ``holds``; ``margin`` is 0 when it holds and ``1 - g`` when the first failing window
        has g groups that receive from nobody outside themselves.  The witness has ``mode``,
        ``window`` and ``windows``: per window its ``start``, ``matrices`` (indices into the
        list), ``root_block``, ``tree`` (rows ``[sender, receiver, k]``: the link
        sender -> receiver, ``S[k][receiver][sender] = 1``), ``permutation`` and
        ``block_sizes``.  The counterexample has ``first_failing_window`` (``start`` and
        ``matrices``) and ``groups``.

    Examples
    --------
    >>> s = [[[1, 0, 0], [1, 1, 0], [0, 0, 1]],
    ...      [[1, 0, 1], [0, 1, 0], [0, 0, 1]],
    ...      [[1, 0, 0], [0, 1, 0], [0, 1, 1]]]          # report sequence (5)
    >>> check_sequence(s, periodic=True).holds, check_sequence(s[1:2]).holds
    (True, False)
    """
    tops = sensing_matrices(matrices)
    k = len(tops)
    mode, length, starts = _windows(k, window, bool(periodic))
    links = _LinkIndex(tops)
    found: list[dict[str, Any]] = []
    bits = witness and length <= _BITS  # first holders from the union's data
    for start, members, union_csr in _sliding_unions(tops, length, starts, bits=bits):
        form = _canonical(union_csr)
        if not form.complete:
            groups = form.source_groups
            return Verdict(
                condition=CONDITION,
                holds=False,
                margin=float(1 - len(groups)),
                tolerance=0.0,
                witness=None,
                counterexample={
                    "first_failing_window": {"start": start, "matrices": members},
                    "groups": groups,
                },
                message=(
                    f"not complete: the union of matrices {_span(members)} has {len(groups)} "
                    f"groups that receive from nobody outside their group"
                ),
            )
        if witness:
            found.append(_window_witness(form, union_csr, start, members, links, bits))
    described = {"union": "the union of the whole list", "periodic": "the union of one period"}
    scope = described.get(mode, f"the union of every window of {length} consecutive matrices")
    return Verdict(
        condition=CONDITION,
        holds=True,
        margin=0.0,
        tolerance=0.0,
        witness={"mode": mode, "window": length, "windows": found} if witness else None,
        counterexample=None,
        message=f"complete: {scope} has a spanning tree ({len(starts)} window(s) checked)",
    )


def _span(members: list[int]) -> str:
    return f"{members[0]}..{members[-1]}" if len(members) > 3 else str(members)


def _window_witness(
    form: CanonicalForm,
    union_csr: sp.csr_array,
    start: int,
    members: list[int],
    links: _LinkIndex,
    bits: bool,
) -> dict[str, Any]:
    root_block = form.blocks[0]
    senders, receivers = _spanning_tree(union_csr, int(root_block[0]))
    if bits:
        holders = _first_holders(union_csr, receivers, senders, start, members)
    else:
        holders = links.first_holder(receivers, senders, members)
    return {
        "start": start,
        "matrices": members,
        "root_block": root_block,
        "tree": np.column_stack([senders, receivers, holders]),
        "permutation": form.permutation,
        "block_sizes": form.block_sizes,
    }


_BITS = 52
"""Windows up to this long carry, in their union's data, a bit per window position (float64
data: csgraph reads it without a copy; integers below 2**53 are exact)."""


def _sliding_unions(
    tops: Sequence[sp.csr_array], length: int, starts: Sequence[int], *, bits: bool
) -> Any:
    """Yield ``(start, member indices, union CSR)`` for each window, updating the union by one
    matrix in and one out per step (one pass over it) instead of re-summing the window.

    With ``bits`` (only for ``length <= _BITS``) the union's value at a link is
    ``sum 2**(p % _BITS)`` over the absolute positions p (``start + w``) of the members
    holding it - consecutive positions, so distinct bits - which :func:`_first_holders`
    reads to name the first matrix holding a link without searching the members."""
    k = len(tops)
    counts: sp.csr_array | None = None
    previous: int | None = None

    as_float = [sp.csr_array(m, dtype=np.float64) for m in tops]

    def weighted(position: int) -> sp.csr_array:
        matrix = as_float[position % k]
        return matrix * float(1 << (position % _BITS)) if bits else matrix

    for start in starts:
        members = [(start + w) % k for w in range(length)]
        if counts is None or previous is None or start != previous + 1:
            parts = [weighted(p) for p in range(start, start + length)]
            while len(parts) > 1:  # pairwise sums: log2(W) passes, not a chain of W
                pairs = range(0, len(parts) - 1, 2)
                parts = [parts[i] + parts[i + 1] for i in pairs] + parts[len(parts) // 2 * 2 :]
            counts = parts[0]
        else:
            change = weighted(start + length - 1) - weighted(previous)
            # one pass over the union; scipy's sums store no zeros, so a link that left is gone
            # (csgraph would count a stored zero as an edge: a test holds scipy to it)
            counts = counts + change
        previous = start
        yield start, members, counts  # a new array each step: never modified after


def _first_holders(
    union: sp.csr_array, receivers: IntArray, senders: IntArray, start: int, members: list[int]
) -> IntArray:
    """The first member of the window holding each link, from the position bits of the union
    (:func:`_sliding_unions`): the lowest bit at or after ``start`` (cyclically mod _BITS)."""
    if receivers.size == 0:
        return np.zeros(0, dtype=np.intp)
    value = np.asarray(union[receivers, senders], dtype=np.uint64).ravel()
    shift = np.uint64(start % _BITS)
    width = np.uint64(_BITS)
    mask = np.uint64((1 << _BITS) - 1)
    rotated = ((value >> shift) | (value << (width - shift))) & mask
    lowest = rotated & (~rotated + np.uint64(1))
    offset = np.log2(lowest.astype(np.float64)).astype(np.intp)  # exact: a power of two
    return np.asarray(members, dtype=np.intp)[offset]


def minimal_complete_subsequence(matrices: Any) -> list[int] | None:
    """Indices of an inclusion-minimal set of the matrices whose union is complete.

    Drops matrices one at a time (last first) while the union of the rest stays complete; the
    result is minimal (no single index can be removed) though not necessarily the smallest.
    Returns None when the union of all of them is not complete.  For report sequence (5) it
    returns the subsequence {S(t_3k), S(t_3k+2)} = ``[0, 2]``.
    """
    tops = sensing_matrices(matrices)
    if not check_sequence(tops, witness=False).holds:
        return None
    keep = list(range(len(tops)))
    for index in reversed(range(len(tops))):
        trial = [i for i in keep if i != index]
        if trial and check_sequence([tops[i] for i in trial], witness=False).holds:
            keep = trial
    return keep
