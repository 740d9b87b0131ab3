"""The groups of agents in contact at an event, each solved by the sliding convention of
:mod:`optcoord.consensus.contacts`: undelayed contacts couple their agents into one group."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components

from optcoord.consensus.contact_surface import Contact
from optcoord.consensus.contacts import contact_velocities, pair_velocities

__all__ = ["group_velocities"]

FloatArray = NDArray[np.float64]


def group_velocities(
    v: FloatArray,
    external: FloatArray,
    recv: NDArray[np.intp],
    send: NDArray[np.intp],
    gains: FloatArray,
    delayed: NDArray[np.bool_],
    slope: FloatArray,
    gain_of: Callable[[NDArray[np.intp], NDArray[np.intp]], FloatArray],
    cache: dict[tuple[bytes, ...], FloatArray] | None = None,
) -> None:
    """Fill ``v`` for the agents in contact, group by group (undelayed contacts couple), by
    :func:`~optcoord.consensus.contacts.contact_velocities`.

    The contacts are links ``recv[c]`` -> ``send[c]`` with ``gains[c]``; a delayed one meets
    an exogenous signal of slope ``slope[c]``.  ``gain_of(rows, cols)`` reads the undelayed
    gains ``alpha[l, j]`` (0 off the links and on delayed links).

    An undelayed contact of a with b means ``x_a = x_b``, so b's link to a, if it has no delay
    too, is in contact as well: the pair is one surface with gains ``alpha[a, b]`` and
    ``alpha[b, a]``.  A delayed link of b to a reads ``x_a(t - tau)``, not ``x_a(t)``: it is
    not on that surface (it is a constant term, or a contact with a delayed signal).  The
    groups are found among the agents in contact only (O(contacts), not O(N)).

    ``cache`` (one dict per interval of fixed gains) remembers each group's velocities by
    everything they depend on - members, constant terms, contacts with their gains and slopes -
    so that an event re-solves only the groups it changed.
    """
    if _PAIRS_IN_BULK and recv.size >= _BULK_CONTACTS and not delayed.any():
        rest = _disjoint_pairs(v, external, recv, send, gain_of)
        if not rest.any():
            return
        recv, send, delayed = recv[rest], send[rest], delayed[rest]
        gains, slope = gains[rest], slope[rest]
    if recv.size <= _FEW_CONTACTS:
        _few_group_velocities(v, external, (recv, send, gains, delayed, slope), gain_of, cache)
        return
    und = ~delayed
    involved = np.unique(np.concatenate([recv, send[und]]))
    a_loc = np.searchsorted(involved, recv[und])
    b_loc = np.searchsorted(involved, send[und])
    size = involved.size
    graph = sp.csr_array((np.ones(a_loc.size), (a_loc, b_loc)), shape=(size, size))
    count, group = connected_components(graph, directed=True, connection="weak")
    low, high = np.minimum(recv[und], send[und]), np.maximum(recv[und], send[und])
    span = int(involved[-1]) + 1
    keys = np.unique(low.astype(np.int64) * span + high)  # each surface once, sorted
    pairs = np.column_stack([keys // span, keys % span]).astype(np.intp).reshape(-1, 2)
    forward = gain_of(pairs[:, 0], pairs[:, 1])
    backward = gain_of(pairs[:, 1], pairs[:, 0])
    pair_group = group[np.searchsorted(involved, pairs[:, 0])]
    lag_group = group[np.searchsorted(involved, recv[delayed])]
    lag_recv, lag_gain, lag_slope = recv[delayed], gains[delayed], slope[delayed]
    by_member = np.argsort(group, kind="stable")
    starts = np.searchsorted(group[by_member], np.arange(count + 1))
    pair_order = np.argsort(pair_group, kind="stable")
    pair_starts = np.searchsorted(pair_group[pair_order], np.arange(count + 1))
    lag_order = np.argsort(lag_group, kind="stable")
    lag_starts = np.searchsorted(lag_group[lag_order], np.arange(count + 1))
    for g in range(count):
        members = involved[by_member[starts[g] : starts[g + 1]]]
        mine = pair_order[pair_starts[g] : pair_starts[g + 1]]
        lags = lag_order[lag_starts[g] : lag_starts[g + 1]]
        key = tuple(
            a.tobytes()
            for a in (
                members,
                external[members],
                pairs[mine],
                forward[mine],
                backward[mine],
                lag_recv[lags],
                lag_gain[lags],
                lag_slope[lags],
            )
        )
        group_data = (members, pairs[mine], forward[mine], backward[mine], lags, external)
        v[members] = _remembered(cache, key, group_data, (lag_recv, lag_gain, lag_slope))


def _disjoint_pairs(
    v: FloatArray,
    external: FloatArray,
    recv: NDArray[np.intp],
    send: NDArray[np.intp],
    gain_of: Callable[[NDArray[np.intp], NDArray[np.intp]], FloatArray],
) -> NDArray[np.bool_]:
    """The groups that are a pair on one undelayed surface (the usual group of a large
    network), all at once by :func:`~optcoord.consensus.contacts.pair_velocities` (``v``
    filled for their agents); returns which contacts are left, those of larger groups."""
    low, high = np.minimum(recv, send), np.maximum(recv, send)
    span = int(high.max()) + 1
    keys, surface = np.unique(low.astype(np.int64) * span + high, return_inverse=True)
    a, b = (keys // span).astype(np.intp), (keys % span).astype(np.intp)
    ends, count = np.unique(np.concatenate([a, b]), return_counts=True)
    alone = count[np.searchsorted(ends, a)] == 1  # both ends on this surface only
    alone &= count[np.searchsorted(ends, b)] == 1
    if alone.any():
        pa, pb = a[alone], b[alone]
        v[pa], v[pb] = pair_velocities(external[pa], external[pb], gain_of(pa, pb), gain_of(pb, pa))
    return np.asarray(~alone[surface.ravel()])


_PAIRS_IN_BULK = True
"""Solve the groups of an event that are pairs in one vectorised step (tests switch it off)."""

_BULK_CONTACTS = 8
"""From this many contacts at an event, its pairs are solved in bulk (below, the grouping path
is cheaper than the array work of finding them)."""


def _few_group_velocities(
    v: FloatArray,
    external: FloatArray,
    contacts: tuple[NDArray[np.intp], NDArray[np.intp], FloatArray, NDArray[np.bool_], FloatArray],
    gain_of: Callable[[NDArray[np.intp], NDArray[np.intp]], FloatArray],
    cache: dict[tuple[bytes, ...], FloatArray] | None,
) -> None:
    """:func:`group_velocities` for a few contacts (the usual event; ``contacts`` its
    ``recv``, ``send``, ``gains``, ``delayed`` and ``slope``): the same groups, keys and
    solutions, found with Python sets and a union-find in place of array sorting."""
    recv, send, gains, delayed, slope = contacts
    recv_l, send_l, lagged = recv.tolist(), send.tolist(), delayed.tolist()
    parent: dict[int, int] = {}

    def find(a: int) -> int:
        parent.setdefault(a, a)
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    surfaces: set[tuple[int, int]] = set()
    for a, b, lag in zip(recv_l, send_l, lagged, strict=True):
        root = find(a)
        if not lag:
            other = find(b)
            if other != root:
                parent[max(root, other)] = min(root, other)
            surfaces.add((min(a, b), max(a, b)))
    pairs = np.array(sorted(surfaces), dtype=np.intp).reshape(-1, 2)
    forward, backward = gain_of(pairs[:, 0], pairs[:, 1]), gain_of(pairs[:, 1], pairs[:, 0])
    members: dict[int, list[int]] = {}
    for a in sorted(parent):
        members.setdefault(find(a), []).append(a)
    mine: dict[int, list[int]] = {}
    for i, (a, _) in enumerate(pairs.tolist()):
        mine.setdefault(find(a), []).append(i)
    lags: dict[int, list[int]] = {}
    for c in np.flatnonzero(delayed).tolist():
        lags.setdefault(find(recv_l[c]), []).append(c)
    for root, group in members.items():
        at = np.array(group, dtype=np.intp)
        own, late = mine.get(root, []), np.array(lags.get(root, []), dtype=np.intp)
        key = tuple(
            a.tobytes()
            for a in (at, external[at], pairs[own], forward[own], backward[own],
                      recv[late], gains[late], slope[late])
        )  # fmt: skip
        group_data = (at, pairs[own], forward[own], backward[own], late, external)
        v[at] = _remembered(cache, key, group_data, (recv, gains, slope))


def _remembered(
    cache: dict[tuple[bytes, ...], FloatArray] | None,
    key: tuple[bytes, ...],
    group: tuple[
        NDArray[np.intp], NDArray[np.intp], FloatArray, FloatArray, NDArray[np.intp], FloatArray
    ],
    lagged: tuple[NDArray[np.intp], FloatArray, FloatArray],
) -> FloatArray:
    """A group's velocities from the interval's cache, or solved (:func:`_solve_group` of
    ``group`` and ``lagged``) and remembered."""
    known = cache.get(key) if cache is not None else None
    if known is None:
        known = _solve_group(*group, lagged)
        if cache is not None:
            if len(cache) > _CACHE_SIZE:
                cache.clear()
            cache[key] = known
    return known


def _solve_group(
    members: NDArray[np.intp],
    pairs: NDArray[np.intp],
    forward: FloatArray,
    backward: FloatArray,
    lags: NDArray[np.intp],
    external: FloatArray,
    lagged: tuple[NDArray[np.intp], FloatArray, FloatArray],
) -> FloatArray:
    """:func:`~optcoord.consensus.contacts.contact_velocities` of one group: its undelayed
    pairs and delayed contacts."""
    local = {int(a): i for i, a in enumerate(members)}
    lag_recv, lag_gain, lag_slope = lagged
    contacts = [
        Contact(local[int(a)], local[int(b)], float(f), float(g))
        for (a, b), f, g in zip(pairs, forward, backward, strict=True)
    ]
    contacts += [
        Contact(local[int(lag_recv[c])], -1, float(lag_gain[c]), slope=float(lag_slope[c]))
        for c in lags
    ]
    return contact_velocities(external[members], contacts)


_FEW_CONTACTS = 64
"""Up to this many contacts at an event, groups are found in Python (sets, union-find)."""

_CACHE_SIZE = 100_000
"""Groups remembered per interval before the cache starts afresh."""
