"""Event-driven integration of one coordinate over an interval without delays, event by event
at the agents an event concerns (report (12) under held gains).

Without delays every term ``alpha_lj sgn(x_j - x_l)`` is constant until its gap closes, so an
agent's velocity changes only at an event in its own contact group.  The loop keeps, per link,
the time its gap will close (``t - gap / rate`` while it closes) and the time it comes within
the contact tolerance; an event is the earliest closing.  At an event only the links that came
within the tolerance and the contacts already held are looked at, only the contact groups of
the agents whose contacts changed are solved (by the sliding convention of
:mod:`optcoord.consensus.contacts`), and only the links of the agents whose velocity changed get
new times.  The contacts, constant terms and velocities are those of the simulator's
evaluation at every link (:func:`~optcoord.consensus.simulation.simulate_event_driven`), which
the tests compare against: a link comes into contact when ``|gap| <= 1e-12 (1 + max |x|)``,
an agent's constant terms are summed over its links in their order, and the groups are solved
by the same functions.  Two rules differ where that evaluation fails at large numbers: the
tolerance is at the scale of the interval's start (``max |x|`` there), and a contact is left
only by a gap beyond the tolerance that is growing.  Positions summed from states of 1e7 carry
errors of 1e-9, and an event at t = 1e4 of a link closing at 1e4 misses its crossing by 1e-8:
by the tolerance of the current positions such a contact is missed (a follower then leaves its
leader and meets it again at every event, or passes it), by these rules it holds.  For
the same reason a link whose crossing time rounds to the current time (a gap below its rate
times the resolution of times there) is in contact.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import cast

import numpy as np
from numpy.typing import NDArray

from optcoord.consensus.contact_surface import Contact
from optcoord.consensus.contact_trees import is_small_tree
from optcoord.consensus.contacts import contact_velocities, pair_velocity, small_tree_velocities
from optcoord.consensus.held_gains import HeldGains
from optcoord.consensus.trajectory import SignalHistory

__all__ = ["LinkIndex", "LinkIndexes", "advance_undelayed", "link_index"]

FloatArray = NDArray[np.float64]

_EPS = float(np.finfo(np.float64).eps)


def _floats(a: FloatArray) -> memoryview[float]:
    """The items of a 1-D float64 array as a memoryview (its buffer's format is ``d``)."""
    return cast("memoryview[float]", a.data)


@dataclass(frozen=True)
class LinkIndex:
    """The held links of an interval indexed for the loop, once for all its coordinates: the
    links as arrays and their ends and gains as lists, the links of receiver a at
    ``rows[a]:rows[a + 1]`` (held links are sorted by receiver, then sender) and those of sender
    a at ``by_sender[senders[a]:senders[a + 1]]``.  A link's gain back on its surface
    (:meth:`back`) is looked up when the link is first in contact."""

    links: HeldGains
    recv_l: list[int]
    send_l: list[int]
    gain_l: list[float]
    rows: list[int]
    by_sender: list[int]
    senders: list[int]
    back_of: dict[int, float] = field(default_factory=dict)

    def back(self, c: int) -> float:
        """``alpha[send, recv]`` of link c (``alpha[recv, send]``): the other gain on its
        surface ``x_recv = x_send``, 0 where the sender does not listen to the receiver."""
        back = self.back_of.get(c)
        if back is None:  # the link from recv to send, among the links of receiver send
            send, recv, rows = self.send_l, self.recv_l[c], self.rows
            end = rows[send[c] + 1]
            i = bisect.bisect_left(send, recv, rows[send[c]], end)
            back = self.back_of[c] = self.gain_l[i] if i < end and send[i] == recv else 0.0
        return back


def link_index(links: HeldGains) -> LinkIndex:
    """The :class:`LinkIndex` of held links."""
    # the links by sender, stably; agent numbers of 16 bits sort by radix
    order = np.argsort(links.send.astype(np.uint16) if links.n <= 2**16 else links.send,
                       kind="stable")  # fmt: skip
    agents = np.arange(links.n + 1)
    return LinkIndex(
        links,
        links.recv.tolist(),
        links.send.tolist(),
        links.gain.tolist(),
        np.searchsorted(links.recv, agents).tolist(),
        order.tolist(),
        np.searchsorted(links.send[order], agents).tolist(),
    )


class LinkIndexes:
    """The :class:`LinkIndex` of each distinct set of held links of one run, built once: a
    periodic sequence under gains that do not depend on the state holds the same links again
    every period.  Keeps the last ``size`` sets (a state-dependent rule rarely repeats one)."""

    def __init__(self, size: int = 32) -> None:
        self.size = size
        self._known: list[tuple[bytes, bytes, LinkIndex]] = []

    def of(self, links: HeldGains) -> LinkIndex:
        """The index of undelayed ``links`` (their keys and gains determine it)."""
        keys, gains = links.keys.tobytes(), links.gain.tobytes()
        # compared byte for byte, not hashed: a comparison stops at the first difference
        for known_keys, known_gains, index in self._known:
            if known_keys == keys and known_gains == gains:
                return index
        if len(self._known) >= self.size:
            del self._known[0]  # the oldest
        index = link_index(links)
        self._known.append((keys, gains, index))
        return index


def advance_undelayed(
    hist: SignalHistory,
    x: FloatArray,
    index: LinkIndex,
    t: float,
    t_end: float,
    budget: int,
) -> tuple[FloatArray, int]:
    """Integrate one coordinate over ``[t, t_end)`` under links without delays (``index``,
    :func:`link_index`); returns ``x(t_end)`` and the events used (at most ``budget``), each
    recorded in ``hist``."""
    loop = _Crossings(x, index, t)
    hist.set_velocity(t, loop.v)
    events = 0
    while t < t_end and events < budget:
        t_next = min(loop.next_crossing(), t_end)
        loop.x, t = hist.step(loop.x, loop.v, t, t_next, t_end)
        events += 1
        if t < t_end and events < budget:
            changed = loop.event(t)
            if hist.delayed_readers:
                hist.set_velocity(t, loop.v, np.asarray(changed, dtype=np.intp))
    return loop.x, events


class _Crossings:
    """The state of the loop: positions and velocities (numpy, and the velocities and constant
    terms as floats too), the contacts held (and among them those whose two sides move at
    different velocities, the only ones that can be left), each link's sign, and per link the
    time its gap closes (``cross``) and comes within the tolerance (``enter``)."""

    first: int
    """The link of the next crossing, set by :meth:`next_crossing`."""

    def __init__(self, x: FloatArray, index: LinkIndex, t: float) -> None:
        links = index.links
        n, recv, send = x.size, links.recv, links.send
        self.recv_l, self.send_l, self.gain_l = index.recv_l, index.send_l, index.gain_l
        self.back = index.back
        self.rows, self.by_sender, self.senders = index.rows, index.by_sender, index.senders
        self.x = x.copy()
        gap = self.x[send]
        gap -= self.x[recv]
        # the contact tolerance, at the scale of the interval's start: without delays no agent
        # leaves the range of the states there, and every position is a sum from those states
        self.tol = tol = 1e-12 * (1.0 + float(np.abs(self.x).max(initial=0.0)))
        sign = np.sign(gap)
        self.sign_m = _floats(sign)  # 0 at a contact held (set by _hold)
        self.held: set[int] = set()
        self.apart: set[int] = set()
        self.at_agent: dict[int, set[int]] = {}
        near = (np.abs(gap) <= tol).nonzero()[0].tolist()
        for c in near:
            self._hold(c)
        ext = cast(FloatArray, np.bincount(recv, weights=links.gain * sign, minlength=n))
        self.v = ext.copy()
        self.ext_l = ext.tolist()
        self.v_l = list(self.ext_l)
        self._resolve(set(self.at_agent), set())  # the groups held at the start
        rate = self.v[send]
        rate -= self.v[recv]
        # t - gap / rate and that less tol / |rate| where the gap closes, inf elsewhere
        closing = (gap * rate < 0).nonzero()[0]
        rate = rate[closing]
        when = t - gap[closing] / rate
        self.cross, self.enter = np.empty(gap.size), np.empty(gap.size)
        self.cross.fill(math.inf)
        self.enter.fill(math.inf)
        self.cross[closing] = when
        self.enter[closing] = when - tol / np.abs(rate)
        # items are read and written through the arrays' memoryviews: a float each, without
        # numpy's cost per call
        self.cross_m, self.enter_m = _floats(self.cross), _floats(self.enter)
        for c in near:  # a contact held has no crossing time
            self.cross_m[c] = self.enter_m[c] = math.inf

    def next_crossing(self) -> float:
        """The earliest closing time (inf if none), its link kept as ``first``."""
        cross = self.cross
        if not cross.size:
            return math.inf
        self.first = c = int(cross.argmin())
        return self.cross_m[c]

    def _hold(self, c: int) -> None:
        self.held.add(c)
        self.sign_m[c] = 0.0
        self.at_agent.setdefault(self.recv_l[c], set()).add(c)
        self.at_agent.setdefault(self.send_l[c], set()).add(c)

    def _release(self, c: int, gap: float) -> None:
        self.held.discard(c)
        self.apart.discard(c)
        self.sign_m[c] = 1.0 if gap > 0 else -1.0
        self.at_agent[self.recv_l[c]].discard(c)
        self.at_agent[self.send_l[c]].discard(c)

    def event(self, t: float) -> list[int]:
        """The contacts, constant terms and velocities at t, the event that
        :meth:`next_crossing` found; returns the agents whose velocity changed (their links get
        new times)."""
        x, v, tol, sign = _floats(self.x), self.v_l, self.tol, self.sign_m
        recv_l, send_l = self.recv_l, self.send_l
        came = self._came(t)
        step = 8.0 * _EPS * max(1.0, abs(t))  # the resolution of times near t
        new: list[int] = []
        missed: list[int] = []
        for c in came:
            s, r = send_l[c], recv_l[c]
            gap = x[s] - x[r]
            # in contact; or closer than its rate covers in the resolution of time (its
            # crossing time rounds to now); or crossed, its gap's sign changed in the last step
            if abs(gap) <= tol + abs(v[s] - v[r]) * step or gap * sign[c] < 0:
                new.append(c)
            else:
                missed.append(c)
        resum: set[int] = set()  # receivers of a link whose sign changed: new constant terms
        concerned: set[int] = set()  # and the agents of those links: their groups changed
        lost: list[int] = []
        for c in list(self.apart):  # a contact whose sides move as one is not left
            s, r = send_l[c], recv_l[c]
            gap = x[s] - x[r]
            if not abs(gap) <= tol and gap * (v[s] - v[r]) > 0:  # apart, and moving apart
                self._release(c, gap)
                resum.add(r)
                concerned.add(s)
                lost.append(c)
        cross, enter = self.cross_m, self.enter_m
        for c in new:
            self._hold(c)
            cross[c] = enter[c] = math.inf  # a contact held has no crossing time
            resum.add(recv_l[c])
            concerned.add(send_l[c])
        concerned |= resum
        changed = self._resolve(concerned, resum) if concerned else []
        self._retime(x, missed + lost, changed, t)
        return changed

    def _came(self, t: float) -> list[int]:
        """The closing links that may touch at t (entering time <= t), the one that crosses at
        t first (:meth:`next_crossing`), their entering times set to inf: each is held or
        retimed at this event."""
        enter, enter_m = self.enter, self.enter_m
        came = [self.first]  # it enters no later than it crosses
        enter_m[self.first] = math.inf
        while True:  # usually no other: a search of the array each, not a mask of it
            c = int(enter.argmin())
            if not enter_m[c] <= t:
                return came
            came.append(c)
            enter_m[c] = math.inf

    def _retime(self, x: memoryview[float], links: list[int], changed: list[int], t: float) -> None:
        """The closing and entering times at t of ``links`` (none held) and of every link of the
        agents whose velocity ``changed`` (``x``: the positions at t), but the contacts held:
        theirs are inf from the instant they are held.  A link closes when its gap and its rate have
        opposite signs; the links of a changed agent are taken from its side, its position and
        velocity read once."""
        v, held, tol, inf = self.v_l, self.held, self.tol, math.inf
        recv_l, send_l, cross, enter = self.recv_l, self.send_l, self.cross_m, self.enter_m
        rows, senders, by_sender = self.rows, self.senders, self.by_sender
        for a in changed:  # every link of an agent whose velocity changed has a new rate
            xa, va = x[a], v[a]
            for c in range(rows[a], rows[a + 1]):  # a receives from s
                if c not in held:
                    s = send_l[c]
                    gap, rate = x[s] - xa, v[s] - va
                    if gap * rate < 0.0:
                        cross[c] = when = t - gap / rate
                        enter[c] = when - tol / abs(rate)
                    else:
                        cross[c] = enter[c] = inf
            for c in by_sender[senders[a] : senders[a + 1]]:  # a sends to r
                if c not in held:
                    r = recv_l[c]
                    gap, rate = xa - x[r], va - v[r]
                    if gap * rate < 0.0:
                        cross[c] = when = t - gap / rate
                        enter[c] = when - tol / abs(rate)
                    else:
                        cross[c] = enter[c] = inf
        for c in links:  # missed or left: none is held
            s, r = send_l[c], recv_l[c]
            gap, rate = x[s] - x[r], v[s] - v[r]
            if gap * rate < 0.0:
                cross[c] = when = t - gap / rate
                enter[c] = when - tol / abs(rate)
            else:
                cross[c] = enter[c] = inf

    def _resolve(self, concerned: set[int], resum: set[int]) -> list[int]:
        """New constant terms of the agents ``resum`` (summed in link order, as numpy's bincount
        sums), the groups of the agents ``concerned`` solved and their contacts sorted into
        ``apart`` (those whose sides move at different velocities, the only ones that can be
        left); returns the agents whose velocity changed."""
        rows, gain, back, sign, ext = self.rows, self.gain_l, self.back, self.sign_m, self.ext_l
        for a in resum:
            total = 0.0
            for c in range(rows[a], rows[a + 1]):
                total += gain[c] * sign[c]
            ext[a] = total
        v, at_agent, recv_l, send_l, apart = (
            self.v_l, self.at_agent, self.recv_l, self.send_l, self.apart
        )  # fmt: skip
        changed: list[int] = []
        seen: set[int] = set()
        for a in concerned:
            if a in seen:
                continue
            mine = at_agent.get(a)
            if not mine:  # alone: its constant terms
                seen.add(a)
                if v[a] != ext[a]:
                    v[a] = ext[a]
                    changed.append(a)
                continue
            c = next(iter(mine))
            r, s = recv_l[c], send_l[c]
            if len(mine) == 1 and len(at_agent[s if r == a else r]) == 1:
                members, held = ([r, s] if r < s else [s, r]), [c]  # a pair on one contact
            else:
                members, held = self._group(a)
            seen.update(members)
            found: Sequence[float]
            if len(members) == 2:  # one surface (contact c among its links): the closed form
                c, lo, hi = held[0], members[0], members[1]
                g, h = (gain[c], back(c)) if recv_l[c] == lo else (back(c), gain[c])
                found = pair_velocity(ext[lo], ext[hi], g, h)
            else:
                found = self._solve_group(members, held)
            for b, w in zip(members, found, strict=True):
                if v[b] != w:
                    v[b] = w
                    changed.append(b)
            for c in held:
                if v[send_l[c]] != v[recv_l[c]]:
                    apart.add(c)
                else:
                    apart.discard(c)
        numpy_v = self.v
        for a in changed:
            numpy_v[a] = v[a]
        return changed

    def _group(self, a: int) -> tuple[list[int], list[int]]:
        """The agents in contact with a, directly or through others, and their contacts."""
        at_agent, recv_l, send_l = self.at_agent, self.recv_l, self.send_l
        members, held, todo = {a}, set(), [a]
        while todo:
            for c in at_agent.get(todo.pop(), ()):
                held.add(c)
                for other in (recv_l[c], send_l[c]):
                    if other not in members:
                        members.add(other)
                        todo.append(other)
        return sorted(members), sorted(held)

    def _solve_group(self, members: list[int], held: list[int]) -> list[float]:
        """A larger group by :func:`contact_velocities` (a small tree by the same route in
        floats), its surfaces ordered as :func:`group_velocities` orders them."""
        local = {a: i for i, a in enumerate(members)}
        surfaces: dict[tuple[int, int], tuple[float, float]] = {}
        for c in held:
            r, s = self.recv_l[c], self.send_l[c]
            forward, backward = self.gain_l[c], self.back(c)
            surfaces[(r, s) if r < s else (s, r)] = (
                (forward, backward) if r < s else (backward, forward)
            )
        contacts = [
            Contact(local[a], local[b], forward, backward)
            for (a, b), (forward, backward) in sorted(surfaces.items())
        ]
        external = [self.ext_l[a] for a in members]
        if is_small_tree(len(members), contacts):
            found = small_tree_velocities(external, contacts)
            if found is not None:
                return found
        return list(contact_velocities(np.array(external), contacts).tolist())
