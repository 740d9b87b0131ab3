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

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from optcoord.consensus.contact_surface import Contact
from optcoord.consensus.contacts import contact_velocities, pair_velocity
from optcoord.consensus.held_gains import HeldGains
from optcoord.consensus.trajectory import SignalHistory

__all__ = ["LinkIndex", "advance_undelayed", "link_index"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

_EPS = float(np.finfo(np.float64).eps)


@dataclass(frozen=True)
class LinkIndex:
    """The held links of an interval indexed for the loop, once for all its coordinates: the
    links as arrays and as lists, each link's gain back on its surface (``back``, the
    undelayed ``alpha[send, recv]``), the links of receiver a at ``rows[a]:rows[a + 1]`` (held
    links are sorted by receiver) and those of sender a at
    ``by_sender[senders[a]:senders[a + 1]]``."""

    links: HeldGains
    recv_l: list[int]
    send_l: list[int]
    back: FloatArray
    rows: list[int]
    by_sender: list[int]
    senders: list[int]


def link_index(links: HeldGains) -> LinkIndex:
    """The :class:`LinkIndex` of held links."""
    order = np.argsort(links.send, kind="stable")
    agents = np.arange(links.n + 1)
    return LinkIndex(
        links,
        links.recv.tolist(),
        links.send.tolist(),
        links.undelayed_gain_of(links.send, links.recv),
        np.searchsorted(links.recv, agents).tolist(),
        order.tolist(),
        np.searchsorted(links.send[order], agents).tolist(),
    )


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
        t_next = min(float(loop.cross.min(initial=np.inf)), t_end)
        loop.x, t = hist.step(loop.x, loop.v, t, t_next, t_end)
        events += 1
        if t < t_end and events < budget:
            changed = loop.event(t)
            if hist.delayed_readers:
                hist.set_velocity(t, loop.v, np.asarray(changed, dtype=np.intp))
    return loop.x, events


class _Crossings:
    """The state of the loop: positions and velocities (numpy, and the velocities and constant
    terms as floats too), the contacts held, each link's sign, and per link the time its gap
    closes (``cross``) and comes within the tolerance (``enter``)."""

    def __init__(self, x: FloatArray, index: LinkIndex, t: float) -> None:
        links = index.links
        n = x.size
        self.recv, self.send, self.gain = links.recv, links.send, links.gain
        self.recv_l, self.send_l, self.back = index.recv_l, index.send_l, index.back
        self.rows, self.by_sender, self.senders = index.rows, index.by_sender, index.senders
        self.x = x.copy()
        gap = self.x[self.send] - self.x[self.recv]
        # the contact tolerance, at the scale of the interval's start: without delays no agent
        # leaves the range of the states there, and every position is a sum from those states
        self.tol = tol = 1e-12 * (1.0 + float(np.abs(self.x).max(initial=0.0)))
        near = np.abs(gap) <= tol
        self.sign = sign = np.sign(gap)
        sign[near] = 0.0
        self.held = set(np.flatnonzero(near).tolist())
        self.at_agent: dict[int, set[int]] = {}
        for c in self.held:
            self._hold(c)
        ext = np.bincount(links.recv, weights=links.gain * sign, minlength=n).astype(np.float64)
        self.v = ext.copy()
        self.ext_l, self.v_l = ext.tolist(), self.v.tolist()
        self._solve_groups(set(self.at_agent))
        rate = self.v[self.send] - self.v[self.recv]
        closing = (gap * rate < 0) & ~near
        rate = np.where(closing, rate, 1.0)
        self.cross = np.where(closing, t - gap / rate, np.inf)
        self.enter = self.cross - tol / np.abs(rate)

    def _hold(self, c: int) -> None:
        self.held.add(c)
        self.sign[c] = 0.0
        self.at_agent.setdefault(self.recv_l[c], set()).add(c)
        self.at_agent.setdefault(self.send_l[c], set()).add(c)

    def _release(self, c: int, gap: float) -> None:
        self.held.discard(c)
        self.sign[c] = 1.0 if gap > 0 else -1.0
        self.at_agent[self.recv_l[c]].discard(c)
        self.at_agent[self.send_l[c]].discard(c)

    def event(self, t: float) -> list[int]:
        """The contacts, constant terms and velocities at t, an event; returns the agents whose
        velocity changed (their links get new times)."""
        x, v, recv_l, send_l, tol = self.x, self.v_l, self.recv_l, self.send_l, self.tol
        came = np.flatnonzero(self.enter <= t).tolist()  # closing links that may touch now
        step = 8.0 * _EPS * max(1.0, abs(t))  # the resolution of times near t
        new: list[int] = []
        missed: list[int] = []
        for c in came:
            s, r = send_l[c], recv_l[c]
            gap = x.item(s) - x.item(r)
            # in contact; or closer than its rate covers in the resolution of time (its
            # crossing time rounds to now); or crossed, its gap's sign changed in the last step
            crossed = abs(gap) <= tol + abs(v[s] - v[r]) * step or gap * self.sign.item(c) < 0
            (new if crossed else missed).append(c)
        lost: list[int] = []
        for c in list(self.held):
            gap = x.item(send_l[c]) - x.item(recv_l[c])
            s, r = send_l[c], recv_l[c]
            if not abs(gap) <= tol and gap * (v[s] - v[r]) > 0:  # apart, and moving apart
                self._release(c, gap)
                lost.append(c)
        for c in new:
            self._hold(c)
        concerned = {a for c in new + lost for a in (recv_l[c], send_l[c])}
        changed = self._resolve(concerned)
        self._retime(new + missed + lost + self._links_at(changed), t, tol)
        return changed

    def _links_at(self, agents: list[int]) -> list[int]:
        rows, senders, by_sender = self.rows, self.senders, self.by_sender
        out: list[int] = []
        for a in agents:
            out.extend(range(rows[a], rows[a + 1]))
            out.extend(by_sender[senders[a] : senders[a + 1]])
        return out

    def _retime(self, which: list[int], t: float, tol: float) -> None:
        """The closing and entering times of links ``which`` from their gaps and rates at t."""
        x, v, held = self.x.item, self.v_l, self.held
        recv_l, send_l, cross, enter = self.recv_l, self.send_l, self.cross, self.enter
        for c in which:
            s, r = send_l[c], recv_l[c]
            gap, rate = x(s) - x(r), v[s] - v[r]
            if gap * rate < 0 and c not in held:
                cross[c] = when = t - gap / rate
                enter[c] = when - tol / abs(rate)
            else:
                cross[c] = enter[c] = np.inf

    def _resolve(self, concerned: set[int]) -> list[int]:
        """New constant terms of the agents whose contacts changed, their groups solved;
        returns the agents whose velocity changed."""
        rows, gain, sign, ext = self.rows, self.gain.item, self.sign.item, self.ext_l
        for a in concerned:
            total = 0.0  # in link order, as numpy's bincount sums
            for c in range(rows[a], rows[a + 1]):
                total += gain(c) * sign(c)
            ext[a] = total
        return self._solve_groups(concerned)

    def _solve_groups(self, concerned: set[int]) -> list[int]:
        """The velocities of the groups of agents ``concerned``; returns the agents whose
        velocity changed."""
        ext, v = self.ext_l, self.v_l
        before: dict[int, float] = {}
        for a in concerned:
            if a in before:
                continue
            members, held = self._group(a)
            for b in members:
                before[b] = v[b]
            if not held:
                v[a] = ext[a]
            elif len(members) == 2:
                v[members[0]], v[members[1]] = self._pair(held[0], members[0], members[1])
            else:
                for b, w in zip(members, self._solve_group(members, held).tolist(), strict=True):
                    v[b] = w
        changed = [a for a, old in before.items() if v[a] != old]
        for a in changed:
            self.v[a] = v[a]
        return changed

    def _group(self, a: int) -> tuple[list[int], list[int]]:
        """The agents in contact with a, directly or through others, and their contacts."""
        at_agent, recv_l, send_l = self.at_agent, self.recv_l, self.send_l
        if not at_agent.get(a):
            return [a], []
        members, held, todo = {a}, set(), [a]
        while todo:
            for c in at_agent.get(todo.pop(), ()):
                held.add(c)
                for other in (recv_l[c], send_l[c]):
                    if other not in members:
                        members.add(other)
                        todo.append(other)
        return sorted(members), sorted(held)

    def _pair(self, c: int, a: int, b: int) -> tuple[float, float]:
        """Two agents ``a < b`` on one surface (contact c among its links): the closed form."""
        g, h = self.gain.item(c), self.back.item(c)  # alpha[recv, send], alpha[send, recv]
        if self.recv_l[c] != a:
            g, h = h, g
        return pair_velocity(self.ext_l[a], self.ext_l[b], g, h)

    def _solve_group(self, members: list[int], held: list[int]) -> FloatArray:
        """A larger group by :func:`contact_velocities`, its surfaces ordered as
        :func:`group_velocities` orders them."""
        local = {a: i for i, a in enumerate(members)}
        surfaces: dict[tuple[int, int], tuple[float, float]] = {}
        for c in held:
            r, s = self.recv_l[c], self.send_l[c]
            forward, backward = self.gain.item(c), self.back.item(c)
            surfaces[(r, s) if r < s else (s, r)] = (
                (forward, backward) if r < s else (backward, forward)
            )
        contacts = [
            Contact(local[a], local[b], forward, backward)
            for (a, b), (forward, backward) in sorted(surfaces.items())
        ]
        external = np.array([self.ext_l[a] for a in members])
        return contact_velocities(external, contacts)
