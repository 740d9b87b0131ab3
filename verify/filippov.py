"""Which Filippov solutions a tied group admits, and do the proof's points hold for all of them?
(report (12), proof of Theorem 1, points (a) and (21))

At an instant where agents of one coordinate are tied (equal within a tolerance) and linked,
the sign law ``x_l' = sum_j alpha_lj sgn(x_j - x_l)`` is discontinuous, and Filippov's
solutions are those whose velocity lies in the convex hull of the vector fields of the
regions around the point.  For a tied group G the regions are the orderings pi of its members
(which is above which): in region pi, member a moves at

``f_pi(a) = e_a + sum_{b in G} alpha_ab sgn_pi(b - a)``,

``e_a = sum_{j not in G} alpha_aj sgn(x_j - x_a)`` its constant terms, ``sgn_pi(b - a)`` +1 when b
is above a in pi.  The group moves *together* at velocity w when ``w 1`` is in the hull
``conv{f_pi}``; the velocities for which it can form an interval ``[w_min, w_max]``, the ends
of two linear programs over the hull (the weights ``lambda_pi >= 0`` of the orderings, summing
to one, with ``sum_pi lambda_pi f_pi = w 1``).

The orderings of m members are m!: up to :data:`MAX_ENUMERATED` members the LPs take them all;
above, they are solved by column generation: a restricted set
of orderings, and a pricing step that finds the ordering of largest reduced cost exactly by
dynamic programming over the subsets of G (placing members from the bottom up: member j put
above the set U gains ``sum_{l in U} (y_l alpha_lj - y_j alpha_jl)``), in ``O(2^m m)`` - exact
for the groups met in practice (up to :data:`MAX_GROUP` members).

What it tells about the proof (Theorem 1, no delays):

* point (a), "the maximum never increases" (and the minimum never decreases), holds for every
  solution through a group tied at the maximum only if ``w_max <= 0`` (at the minimum,
  ``w_min >= 0``);
* step (21), "a minimum agent with a neighbour above will increase", holds for every solution
  only if ``w_min > 0`` at a minimum group with a neighbour above (at a maximum group with a
  neighbour below, ``w_max < 0``).

Only solutions that keep the tied group together are covered: a Filippov solution may also
split it (some members leave the extreme), and the members left at the extreme then form a
smaller tied group, which the check meets at the run's next sample if the run made that choice.
The checker shares no code with optcoord's simulator; it reads the run's samples and gains.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components

from verify.equality_lp import GrowingLP, solve_equality_lp
from verify.inputs import InvalidInput, instant_matrices
from verify.verdict import Verdict

__all__ = [
    "MAX_ENUMERATED",
    "MAX_GROUP",
    "MAX_ROUNDS",
    "GroupRange",
    "check_tied_extremes",
    "common_velocity_range",
]

FloatArray = NDArray[np.float64]

MAX_GROUP = 16
"""The largest tied group whose range is computed (the pricing step is ``O(2^m m)``)."""


@dataclass(frozen=True)
class GroupRange:
    """The common velocities a tied group admits.

    Attributes
    ----------
    members : tuple of int
        The agents of the group.
    low, high : float or None
        ``[w_min, w_max]``; None when the group admits no common velocity (every Filippov
        solution splits it) or was not decided (``decided`` False).
    decided : bool
        False for a group larger than :data:`MAX_GROUP` or an LP that did not solve.
    message : str
    """

    members: tuple[int, ...]
    low: float | None
    high: float | None
    decided: bool
    message: str


def common_velocity_range(gains: ArrayLike, constant: ArrayLike) -> GroupRange:
    """``[w_min, w_max]`` of the common velocities of one tied group (module docstring).

    Parameters
    ----------
    gains : (m, m) array_like
        ``alpha_ab`` among the members (receiver a, sender b); the diagonal is ignored.
    constant : (m,) array_like
        ``e_a``: each member's terms from agents outside the group.

    Examples
    --------
    >>> r = common_velocity_range([[0, 1.0], [1.0, 0]], [0.5, 0.5])  # a mutual pair, pushed up
    >>> round(r.low, 12), round(r.high, 12)
    (0.5, 0.5)
    """
    a = np.array(gains, dtype=np.float64)
    e = np.asarray(constant, dtype=np.float64).ravel()
    m = e.size
    if a.shape != (m, m) or not np.all(np.isfinite(a)) or not np.all(np.isfinite(e)):
        raise InvalidInput(f"gains, constant: expected finite (m, m) and (m,), got {a.shape}")
    np.fill_diagonal(a, 0.0)
    members = tuple(range(m))
    if m > MAX_GROUP:
        return GroupRange(members, None, None, False, f"{m} members: above MAX_GROUP")
    if m == 1:
        return GroupRange(members, float(e[0]), float(e[0]), True, "one agent")
    ends = []
    fields = _all_fields(a, e) if m <= MAX_ENUMERATED else None
    hull = _Hull(a, e) if fields is None else None
    for sense in (1.0, -1.0):
        try:
            end = _extreme(hull, sense) if fields is None else _extreme_over(fields, sense)
        except _NotConverged:
            return GroupRange(members, None, None, False, f"not decided in {MAX_ROUNDS} rounds")
        if end is None:
            return GroupRange(members, None, None, True, "no common velocity: the group splits")
        ends.append(end)
    low, high = ends[0], ends[1]
    return GroupRange(members, low, high, True, f"common velocities [{low:.6g}, {high:.6g}]")


MAX_ENUMERATED = 6
"""Groups of at most this many members are solved over all their orderings at once (6! = 720
columns); larger ones by column generation (at 7 members, a fifth of the cost of the 5,040
columns, measured on a campaign's tied groups, the ends agreeing to 7e-10 of the gains)."""


def _all_fields(a: FloatArray, e: FloatArray) -> FloatArray:
    """``f_pi`` for every ordering pi of the members, (m, m!)."""
    m = e.size
    orders = np.array(list(itertools.permutations(range(m))), dtype=np.int64)  # bottom first
    rank = np.empty_like(orders)
    rank[np.arange(orders.shape[0])[:, None], orders] = np.arange(m)[None, :]
    above = np.sign(rank[:, None, :] - rank[:, :, None]).astype(np.float64)  # (P, a, b)
    return np.asarray((e[None, :] + (above * a[None, :, :]).sum(axis=2)).T, dtype=np.float64)


def _extreme_over(fields: FloatArray, sense: float) -> float | None:
    """min (sense +1) or max (-1) of w with ``w 1`` in the hull of the columns of ``fields``;
    None when the hull holds no common velocity (the LP is infeasible)."""
    m, p = fields.shape
    scale = float(np.abs(fields).max(initial=0.0)) or 1.0
    a_eq = np.zeros((m + 1, p + 1))
    a_eq[:m, :p] = fields / scale
    a_eq[:m, p] = -1.0
    a_eq[m, :p] = 1.0
    b_eq = np.zeros(m + 1)
    b_eq[m] = 1.0
    cost = np.zeros(p + 1)
    cost[p] = sense
    lower = np.r_[np.zeros(p), -np.inf]
    res = solve_equality_lp(cost, a_eq, b_eq, lower, np.full(p + 1, np.inf))
    if res is None:
        return None
    return float(res.x[p]) * scale


def _field(a: FloatArray, e: FloatArray, order: tuple[int, ...]) -> FloatArray:
    """``f_pi``: the members' velocities in the region where they are ordered ``order``
    (bottom first)."""
    rank = np.empty(len(order), dtype=np.int64)
    rank[list(order)] = np.arange(len(order))
    above = np.sign(rank[None, :] - rank[:, None]).astype(np.float64)  # +1: b above a
    return np.asarray(e + (a * above).sum(axis=1), dtype=np.float64)


def _best_order(a: FloatArray, y: FloatArray) -> tuple[float, tuple[int, ...]]:
    """The ordering maximising ``y . (f_pi - e)`` by dynamic programming over subsets: the
    value and the ordering (bottom first).  Placing members from the bottom up, each pair is
    decided when its upper member j is put above the set U already placed: it adds
    ``sum_{l in U} (y_l a_lj - y_j a_jl)`` (l sees j above it, j sees l below).  The subsets of
    one size are extended together (numpy over all subsets and members at once)."""
    m = y.size
    best = np.full(1 << m, -np.inf)
    best[0] = 0.0
    choice = np.zeros(1 << m, dtype=np.int64)
    weights = 1 << np.arange(m)
    layer = np.zeros(1, dtype=np.int64)
    for _ in range(m):
        inside = (layer[:, None] & weights[None, :]) != 0  # (S, m)
        mask = inside.astype(np.float64)
        gain = (mask * y) @ a - y[None, :] * (mask @ a.T)  # (S, m): j put above the subset
        rows, cols = np.nonzero(~inside)
        nxt = layer[rows] | weights[cols]
        value = best[layer[rows]] + gain[rows, cols]
        order = np.lexsort((value, nxt))  # by next subset, the best value last
        nxt, value, cols = nxt[order], value[order], cols[order]
        last = np.append(nxt[1:] != nxt[:-1], True)
        best[nxt[last]], choice[nxt[last]] = value[last], cols[last]
        layer = nxt[last]
    found = []
    subset = (1 << m) - 1
    while subset:
        j = int(choice[subset])
        found.append(j)
        subset &= ~(1 << j)
    return float(best[(1 << m) - 1]), tuple(reversed(found))


MAX_ROUNDS = 100
"""Rounds of column generation before a group is reported undecided."""


class _NotConverged(Exception):
    """Column generation did not prove optimality within :data:`MAX_ROUNDS` rounds."""


class _Hull:
    """The restricted problem of column generation for one group, shared by both ends: the
    orderings met so far as columns of one :class:`~verify.equality_lp.GrowingLP` - variables
    w, s+ (m), s- (m) (an elastic slack, penalised), then lambda per ordering; rows
    ``f lambda - w 1 + s+ - s- = 0`` and ``sum lambda = 1`` - so the second end starts from
    the first one's columns and basis."""

    PENALTY = 1e3

    def __init__(self, a: FloatArray, e: FloatArray) -> None:
        m = e.size
        self.m = m
        self.scale = float(np.abs(e).max(initial=0.0) + np.abs(a).sum(axis=1).max(initial=0.0))
        self.scale = self.scale or 1.0
        self.a, self.e = a / self.scale, e / self.scale
        self.lp = GrowingLP(np.r_[np.zeros(m), 1.0])
        eye = np.vstack([np.eye(m), np.zeros((1, m))])
        fixed = np.column_stack([np.r_[-np.ones(m), 0.0], eye, -eye])
        self.lp.add_columns(np.r_[0.0, np.full(2 * m, self.PENALTY)],
                            np.r_[-np.inf, np.zeros(2 * m)], np.full(1 + 2 * m, np.inf),
                            fixed)  # fmt: skip
        self.orders: set[tuple[int, ...]] = set()
        rng = np.random.default_rng(0)
        start = [tuple(int(i) for i in np.argsort(e)), tuple(int(i) for i in np.argsort(-e))]
        start += [tuple(int(i) for i in rng.permutation(m)) for _ in range(4 * m)]
        self.add(start)

    def add(self, orders: list[tuple[int, ...]]) -> None:
        new = [o for o in dict.fromkeys(orders) if o not in self.orders]
        if not new:
            return
        self.orders.update(new)
        count = len(new)
        columns = np.ones((self.m + 1, count))  # the last row: sum lambda = 1
        columns[: self.m] = np.array([_field(self.a, self.e, o) for o in new]).T
        self.lp.add_columns(np.zeros(count), np.zeros(count), np.full(count, np.inf), columns)


def _extreme(hull: _Hull | None, sense: float) -> float | None:
    """min (sense +1) or max (sense -1) of w with ``w 1 in conv{f_pi}``, by column generation
    on ``hull``; None when no w is (the restricted problem, completed by pricing, stays
    infeasible)."""
    assert hull is not None
    m = hull.m
    hull.lp.set_cost(0, sense)
    for _ in range(MAX_ROUNDS):
        res = hull.lp.solve()
        if res is None:
            return None
        y = res.duals[:m]
        mu = float(res.duals[m])
        value, order = _best_order(hull.a, y)
        value += float(y @ hull.e)
        # optimal when no ordering has a negative reduced cost beyond the LP's own tolerance,
        # or the best one is a column already (its reduced cost is then rounding)
        if -(value + mu) >= -1e-9 or order in hull.orders:
            if np.abs(res.x[1 : 1 + 2 * m]).max(initial=0.0) > 1e-9:
                return None  # the hull holds no common velocity
            return float(res.x[0]) * hull.scale
        # the best ordering and its neighbours by one swap of adjacent members
        found = []
        for i in range(m):
            swapped = list(order)
            if i:
                swapped[i - 1], swapped[i] = swapped[i], swapped[i - 1]
            found.append(tuple(swapped))
        hull.add(found)
    raise _NotConverged


def check_tied_extremes(
    t: ArrayLike,
    x: ArrayLike,
    switch_times: ArrayLike,
    alpha: Any,
    *,
    tie_rtol: float = 1e-11,
) -> Verdict:
    """Point (a) and step (21) for every Filippov solution, at the run's tied extremes.

    At each segment start of the run (Theorem 1: no delays), in each coordinate not yet at consensus
    (spread above the tie tolerance), the agents tied with the maximum (within ``tie_rtol (1 + max
    |x|)``) and linked to it among themselves form a group, and so for the minimum;
    :func:`common_velocity_range` gives the common velocities it admits.  The verdict holds when,
    for every solution that keeps such a group together, point (a) holds (``w_max <= 0`` at a
    maximum, ``w_min >= 0`` at a minimum, to 1e-9 of the group's gains) and step (21) is not
    contradicted (a group with a member hearing an agent inwards admits some common velocity
    inwards).  Its counterexample names the first group where point (a) fails, else the first
    where step (21) fails for every such solution - the point, the time, the coordinate, the
    agents, their gains and constant terms, the range and the simulated velocity - with the
    counts: the groups where every, some or none of the common velocities move inwards, where
    the simulated solution does, and where some moves outwards.

    Parameters
    ----------
    t, x, switch_times, alpha
        As :func:`verify.run_consistency.check_run_consistency` (the run's samples, instants
        and gains).
    tie_rtol : float
        Agents within ``tie_rtol (1 + max |x|)`` of an extreme are tied with it.
    """
    ts = np.asarray(t, dtype=np.float64)
    xs = np.asarray(x, dtype=np.float64)
    xs = xs[:, :, None] if xs.ndim == 2 else xs
    tk = np.asarray(switch_times, dtype=np.float64)
    if ts.ndim != 1 or xs.ndim != 3 or xs.shape[0] != ts.size or ts.size < 2:
        raise InvalidInput(f"t, x: expected (T,) and (T, N, n), got {ts.shape} and {xs.shape}")
    gains = instant_matrices(alpha, tk.size, xs.shape[1], "alpha")
    tol = tie_rtol * (1.0 + float(np.abs(xs).max()))
    tally = _Tally()
    seen: dict[tuple[bytes, ...], GroupRange] = {}
    for place, group, sub, constant, velocity in _tied_extreme_groups(ts, xs, tk, gains, tol):
        key = (group.tobytes(), sub.tobytes(), constant.tobytes())
        if key not in seen:
            seen[key] = common_velocity_range(sub, constant)
        tally.add(place, group, sub, constant, velocity, seen[key])
    return tally.verdict()


def _tied_extreme_groups(
    ts: FloatArray, xs: FloatArray, tk: FloatArray, gains: list[sp.csr_array], tol: float
) -> Iterator[tuple[dict[str, Any], NDArray[np.intp], FloatArray, FloatArray, FloatArray]]:
    """Each tied extreme group at each segment start: where (time, instant, coordinate,
    extreme), its members, their gains among themselves, their constant terms and the
    segment's velocities.  Only samples where two agents are tied at an extreme and not all
    agents are tied (at consensus the extremes are one group and the question is moot)."""
    n = xs.shape[1]
    starts = np.flatnonzero(np.diff(ts) > 0)
    k_of = np.searchsorted(tk, ts[starts], side="right") - 1
    top, bottom = xs.max(axis=1, keepdims=True), xs.min(axis=1, keepdims=True)
    at_top = (np.abs(xs - top) <= tol).sum(axis=1)  # (T, n)
    at_bottom = (np.abs(xs - bottom) <= tol).sum(axis=1)
    spread = (top - bottom)[:, 0, :]
    found: dict[tuple[int, bytes, int], NDArray[np.intp] | None] = {}  # the groups met so far
    for s, k in zip(starts, k_of, strict=True):
        if k < 0:
            continue
        mat = gains[int(k)].tocsr()
        for c in range(xs.shape[2]):
            if spread[s, c] <= tol:
                continue
            state = xs[s, :, c]
            velocity = (xs[s + 1, :, c] - state) / (ts[s + 1] - ts[s])
            for side, count in ((1.0, at_top[s, c]), (-1.0, at_bottom[s, c])):
                if count < 2:
                    continue
                extreme = top[s, 0, c] if side > 0 else bottom[s, 0, c]
                tied = np.flatnonzero(np.abs(state - extreme) <= tol)
                anchor = int(np.argmax(state[tied]) if side > 0 else np.argmin(state[tied]))
                key = (int(k), tied.tobytes(), anchor)
                if key not in found:
                    found[key] = _linked_group(mat, tied, anchor)
                group = found[key]
                if group is None:
                    continue
                outside = np.setdiff1d(np.arange(n), group)
                gap = state[outside][None, :] - state[group][:, None]
                sign = np.where(np.abs(gap) <= tol, 0.0, np.sign(gap))
                rows = mat[group].toarray()
                constant = (rows[:, outside] * sign).sum(axis=1)
                place = {"time": float(ts[s]), "instant": int(k), "coordinate": c, "side": side}
                yield place, group, rows[:, group], constant, velocity


class _Tally:
    """The counts of :func:`check_tied_extremes` and the first group that breaks point (a) or,
    failing that, step (21)."""

    def __init__(self) -> None:
        names = ("groups", "inward_every", "inward_some_not_every", "inward_simulated")
        more = ("outward_some", "inward_none", "undecided")
        self.counts = dict.fromkeys((*names, *more), 0)
        self.first: dict[str, Any] | None = None
        self.first_step: dict[str, Any] | None = None
        self.worst = 0.0

    def add(
        self,
        place: dict[str, Any],
        group: NDArray[np.intp],
        sub: FloatArray,
        constant: FloatArray,
        velocity: FloatArray,
        found: GroupRange,
    ) -> None:
        if not found.decided:
            self.counts["undecided"] += 1
            return
        self.counts["groups"] += 1
        if found.low is None or found.high is None:
            return  # no common velocity: every solution splits the group
        side = place["side"]
        size = float(np.abs(sub).sum(axis=1).max() + np.abs(constant).max()) or 1.0
        slack = 1e-9 * size
        outward = found.high if side > 0 else -found.low  # up at a maximum, down at a minimum
        every = (found.high < -slack) if side > 0 else (found.low > slack)
        some = (found.low < -slack) if side > 0 else (found.high > slack)
        pulled = bool(np.any(constant != 0.0))  # a member hears an agent inwards: (21) applies
        # the simulated extreme: its fastest member outwards (the group may split)
        sim = float(velocity[group].max() if side > 0 else velocity[group].min())
        self.counts["inward_every"] += int(every)
        self.counts["inward_some_not_every"] += int(some and not every)
        self.counts["inward_simulated"] += int(side * sim < -slack)
        record = {
            **{k: v for k, v in place.items() if k != "side"},
            "extreme": "maximum" if side > 0 else "minimum",
            "agents": group.tolist(),
            "gains": sub.tolist(),
            "constant": constant.tolist(),
            "range": [found.low, found.high],
            "simulated": sim,
        }
        if pulled and not some:
            self.counts["inward_none"] += 1
            if self.first_step is None:
                self.first_step = {**record, "point": "step (21)"}
        if outward > slack:
            self.counts["outward_some"] += 1
            self.worst = max(self.worst, outward / size)
            if self.first is None:
                self.first = {**record, "point": "point (a)"}

    def verdict(self) -> Verdict:
        counts = self.counts
        name = "proof points (a) and (21) for every Filippov solution at the tied extremes"
        first = self.first or self.first_step
        if first is not None:
            where = first["extreme"]
            low, high = first["range"]
            head = (
                f"at t = {first['time']:.6g} agents {first['agents']} tied at the {where} admit "
                f"common velocities [{low:.3g}, {high:.3g}]"
            )
            if self.first is not None:
                move = "rise" if where == "maximum" else "fall"
                why = (
                    f": a genuine Filippov solution lets the {where} {move} (the simulated one "
                    f"moves at {first['simulated']:.3g}), so proof point (a) fails for it "
                    f"({counts['outward_some']} of {counts['groups']} groups)"
                )
            else:
                why = (
                    ", none of them inwards although a member hears an agent inwards: step (21) "
                    "fails for every solution that keeps them together "
                    f"({counts['inward_none']} of {counts['groups']} groups)"
                )
            return Verdict(name, False, -self.worst, 1e-9, None, {**first, **counts}, head + why)
        undecided = counts["undecided"]
        return Verdict(
            name,
            True,
            0.0,
            1e-9,
            dict(counts),
            None,
            f"{counts['groups']} tied extreme groups: point (a) holds for every solution that "
            f"keeps them together; step (21) (the extreme moves inwards) holds for every such "
            f"solution at {counts['inward_every']}, for some but not all at "
            f"{counts['inward_some_not_every']}, for the simulated one at "
            f"{counts['inward_simulated']}" + (f"; {undecided} not decided" if undecided else ""),
        )


def _linked_group(
    mat: sp.csr_array, tied: NDArray[np.intp], anchor: int
) -> NDArray[np.intp] | None:
    """The agents of ``tied`` (those at an extreme) linked to ``tied[anchor]`` (the extreme
    agent) among themselves, weakly connected through links between tied agents, sorted; None
    when the extreme agent is alone."""
    if tied.size < 2:
        return None
    linked = mat[tied].toarray()[:, tied] != 0  # the tied agents' rows: one slice, dense
    np.fill_diagonal(linked, False)
    _, label = connected_components(
        sp.csr_array(linked.astype(np.int8)), directed=True, connection="weak"
    )
    group = tied[label == label[anchor]]
    return None if group.size < 2 else np.sort(group)
