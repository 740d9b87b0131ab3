"""Velocities of agents in contact under sign control: the sliding convention of the simulator.

Under ``u_l = sum_j alpha_lj sgn(y_lj - x_l)`` with ``y_lj = x_j(t - tau_lj)``, every term is
constant while ``y_lj != x_l``.  When ``x_l`` meets ``y_lj`` (a *contact*) the term is set-valued:
this module applies Filippov's regularisation term by term, in the form of Utkin's equivalent
control - each contact has a switching value ``s in [-1, 1]`` in place of ``sgn(0)`` - with two
rules:

* consistency: a contact whose two sides move apart takes the sign they move apart with
  (``s = sgn(d)``, ``d`` the rate of change of ``y_lj - x_l``); a contact that persists
  (``d = 0``) slides with any ``s`` in ``[-1, 1]``;
* one surface per undelayed pair: the contact of l with j and of j with l (both with zero
  delay) is the single surface ``x_l = x_j``, so ``s_jl = -s_lj``.

The equations ``v_l = e_l + sum_c alpha_c s_c`` (``e_l`` the constant terms) with those rules can
have several solutions; among them the simulator takes the one that keeps the most together
(least total separation rate ``sum_c |d_c|``), and among those the one closest to ``e`` (least
``sum_l |v_l - e_l|``).  The consistency rule is a complementarity condition, so each selection
is a small mixed-integer linear program; the velocities of the pattern so chosen are then
polished by LPs solved to tight tolerances, which keep its least separation (all on HiGHS,
:mod:`optcoord.consensus.highs_programs`).  Exact
shortcuts come first, each tested against the MILP route: a group whose constant terms keep
every contact, unchanged; a pair on one undelayed surface in closed form; any other group that
can move as one (``_together``: no separation, so the first level is settled), by a square
system or one LP; and a group of at most three contacts that cannot, by enumerating its sign
patterns (:mod:`optcoord.consensus.contact_patterns`, which hands singular or tied cases back to
the MILP).  A tree of three or four agents on undelayed surfaces takes those same steps in
floats (:mod:`optcoord.consensus.contact_trees`), and what it cannot decide goes this route.

``sgn(0) = 0`` itself (report (12)) is what a term contributes at an isolated instant of
equality that is not a contact in this sense - for example the fixed-step integrator uses it
literally.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from optcoord.consensus.contact_patterns import (
    MAX_CONTACTS,
    Singular,
    enumerated_velocities,
    group_bound,
    pattern_answers,
    pattern_system,
    pattern_velocities,
    plausible,
)
from optcoord.consensus.contact_settling import (
    fixed_point_velocities,
    settle,
    single_agent_velocity,
)
from optcoord.consensus.contact_surface import Contact, keeps_every_contact
from optcoord.consensus.contact_trees import is_small_tree, tree_velocities
from optcoord.consensus.highs_programs import LP_TOLERANCE, solve_program

__all__ = [
    "ContactError",
    "contact_velocities",
    "pair_velocities",
    "pair_velocity",
    "small_tree_velocities",
]

FloatArray = NDArray[np.float64]


class ContactError(RuntimeError):
    """HiGHS found no consistent velocity assignment (should not happen: one always exists)."""


_TREES = True
"""Whether small trees of undelayed surfaces take :mod:`optcoord.consensus.contact_trees`
(tests compare it with the route in numpy)."""


def contact_velocities(external: FloatArray, contacts: list[Contact]) -> FloatArray:
    """Velocities of a group of agents in contact, by the rules of the module docstring.

    The answer does not depend on the group's scale: the sign law is homogeneous of degree one in
    the gains, the constant terms and the slopes, and the search for a sign pattern runs on them
    divided by a power of two near their largest magnitude (an exact scaling).  Whatever finds the
    pattern, the velocities are then settled from it
    (:func:`~optcoord.consensus.contact_settling.settle`): each sliding component moves at one
    velocity, inside every member's own Filippov interval, and every separating contact separates
    the way its sign says, each to rounding relative to the numbers of the agents concerned.  A
    pattern that fails those checks is never returned.

    Parameters
    ----------
    external : (m,) ndarray
        ``e_l``: the sum of the terms of agent l that are not contacts.
    contacts : list of Contact

    Returns
    -------
    (m,) ndarray
        The velocities ``v_l``.

    Raises
    ------
    ContactError
        When neither the enumeration nor the MILP yields a pattern that passes the checks.
    """
    m, p, values = external.size, len(contacts), external.tolist()
    if p == 0 or keeps_every_contact(values, contacts):
        return external.astype(np.float64)
    if m == 1 and all(c.other < 0 for c in contacts):
        slopes = np.array([c.slope for c in contacts])
        gains = np.array([c.gain for c in contacts])
        return np.array([single_agent_velocity(float(external[0]), slopes, gains)])
    if m == 2 and p == 1 and contacts[0].other >= 0:
        con = contacts[0]
        out = external.astype(np.float64)
        e = external[[con.agent, con.other]]
        v_a, v_b = pair_velocities(e[:1], e[1:], np.array([con.gain]), np.array([con.gain_back]))
        out[con.agent], out[con.other] = v_a[0], v_b[0]
        return out
    if is_small_tree(m, contacts):  # the same route in floats
        tree = small_tree_velocities(values, contacts)
        if tree is not None:
            return np.array(tree)
    magnitude = max(
        float(np.abs(external).max(initial=0.0)),
        max(max(abs(c.gain), abs(c.gain_back), abs(c.slope)) for c in contacts),
    )
    if magnitude == 0.0:
        return np.zeros(m)
    unit = 2.0 ** np.ceil(np.log2(magnitude))  # dividing by a power of two is exact
    scaled_e = external / unit
    scaled = [Contact(c.agent, c.other, c.gain / unit, c.gain_back / unit, c.slope / unit)
              for c in contacts]  # fmt: skip
    big = group_bound(scaled)
    together = _together(scaled_e, scaled)  # moving as one: no separation, the least there is
    if together is not None:
        settled = settle(external, contacts, np.zeros(p, np.int8), together * unit)
        if settled is not None:
            return settled
    if p <= MAX_CONTACTS:  # a small group: its sign patterns, exact (None: ask the MILP)
        found = enumerated_velocities(scaled_e, scaled, 1e-12 * big, apart=together is None)
        if found is not None:
            settled = settle(external, contacts, found[1], found[0] * unit)
            if settled is not None:
                return settled
    v, structure = _solve(scaled_e, scaled, big)
    polished = _polish(scaled_e, scaled, structure, least_separation=True)
    guess = (v if polished is None else polished) * unit
    settled = settle(external, contacts, structure, guess)
    if settled is None and p <= MAX_EXHAUSTIVE:
        every = _exhaustive(scaled_e, scaled)
        settled = None if every is None else every * unit
    if settled is None:
        settled = fixed_point_velocities(external, contacts)
    if settled is None:
        raise ContactError(
            f"no sign pattern found for a group of {m} agents and {p} contacts passes the "
            f"exactness checks (pattern {structure.tolist()})"
        )
    return settled


def small_tree_velocities(external: list[float], contacts: list[Contact]) -> list[float] | None:
    """:func:`contact_velocities` of a small tree of undelayed surfaces
    (:func:`~optcoord.consensus.contact_trees.is_small_tree`) in floats, by the same route; None
    when the general route must decide."""
    if not _TREES:
        return None
    if keeps_every_contact(external, contacts):
        return list(external)
    return tree_velocities(external, contacts)


def _together(external: FloatArray, contacts: list[Contact]) -> FloatArray | None:
    """The group moving as one - every contact sliding, no separation, the convention's first
    level at its least - or None when it cannot.  Each agent's own Filippov interval
    ``[e_a - g_a, e_a + g_a]`` (``g_a`` the gains of its contacts) must share a point, else no
    common velocity exists and nothing is solved (to rounding of the test: an interval that
    only touches the others may hold the answer).  Then the all-sliding pattern's square system
    when it has one (a tree of surfaces: one velocity, no choice), else the least-motion LP of
    :func:`_polish` with every contact sliding (infeasible: None)."""
    m, p = external.size, len(contacts)
    reach = np.zeros(m)
    for con in contacts:
        reach[con.agent] += con.gain
        if con.other >= 0:
            reach[con.other] += con.gain_back
    rounding = 1e-12 * (float(np.abs(external).max()) + float(reach.max()))  # of the test itself
    if float((external - reach).max()) > float((external + reach).min()) + rounding:
        return None
    sliding = np.zeros(p, np.int8)
    if p < m:
        g, d, q = pattern_system(external, contacts)
        try:
            return pattern_velocities(external, g, d, q, sliding, 0.0)
        except Singular:
            pass
    return _polish(external, contacts, sliding)


MAX_EXHAUSTIVE = 7
"""Groups with at most this many contacts whose MILP pattern does not settle
(:func:`~optcoord.consensus.contact_settling.settle`) are solved by trying every sign pattern
(3**7 = 2,187)."""


def _exhaustive(external: FloatArray, contacts: list[Contact]) -> FloatArray | None:
    """The convention by every sign pattern, exactly: each pattern's velocities by its square system
    (:func:`~optcoord.consensus.contact_patterns.pattern_answers`; when that is singular and the
    pattern is :func:`~optcoord.consensus.contact_patterns.plausible`, the least-motion LP of
    :func:`_polish`), settled by :func:`~optcoord.consensus.contact_settling.settle`; of the
    consistent answers, the least total separation ``sum |d|``, then the least motion
    ``sum |v - e|``.  The answer when a solver's tolerance mistook a rate near zero for a slide
    (rates of 1e-12 between agents whose gains differ by rounding)."""
    _, d, q = pattern_system(external, contacts)
    signs, velocities, singular = pattern_answers(external, contacts, 0.0)
    candidates = list(zip(signs, velocities, strict=True))
    for sign in singular[plausible(external, contacts, singular)]:
        v = _polish(external, contacts, sign)
        if v is not None:
            candidates.append((sign, v))
    best: tuple[float, float] | None = None
    answer: FloatArray | None = None
    for sign, v in candidates:
        settled = settle(external, contacts, sign, v)
        if settled is None:
            continue
        key = (float(np.abs(d @ settled + q).sum()), float(np.abs(settled - external).sum()))
        if best is None or key < best:
            best, answer = key, settled
    return answer


_EPS = float(np.finfo(np.float64).eps)


def pair_velocities(
    e_a: FloatArray, e_b: FloatArray, g: FloatArray, h: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Pairs of agents on one undelayed surface each, the most frequent group: the MILP's
    answer in closed form, for arrays of pairs.

    With ``v_a = e_a + g s``, ``v_b = e_b - h s`` (a listens to b with g, b to a with h) the
    rate apart is ``d = (e_b - e_a) - (g + h) s``: a pair slides together (d = 0) when
    ``|e_b - e_a| <= g + h`` - at the gain-weighted mean ``(h e_a + g e_b) / (g + h)``, exactly
    one velocity, put inside both agents' own intervals ``[e_a - g, e_a + g]`` and
    ``[e_b - h, e_b + h]`` - and otherwise separates with ``s = sgn(e_b - e_a)``, the only
    consistent side.  The test is exact up to rounding of the pair's own numbers
    (``8 eps (|e_a| + |e_b| + g + h)``), so the answer does not depend on the pair's scale."""
    apart = e_b - e_a
    tolerance = 8.0 * _EPS * (np.abs(e_a) + np.abs(e_b) + g + h)
    slide = np.abs(apart) <= g + h + tolerance
    side = np.sign(apart)
    held = g + h > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        together = (h * e_a + g * e_b) / (g + h)
    low, high = np.maximum(e_a - g, e_b - h), np.minimum(e_a + g, e_b + h)
    # inside both intervals; when rounding leaves them apart, exactly inside the smaller
    # agent's (the larger one's is missed by rounding of its own numbers)
    small_a = np.abs(e_a) + g <= np.abs(e_b) + h
    own_low, own_high = np.where(small_a, e_a - g, e_b - h), np.where(small_a, e_a + g, e_b + h)
    together = np.where(
        low <= high, np.clip(together, low, high), np.clip(together, own_low, own_high)
    )
    v_a = np.where(slide, np.where(held, together, e_a), e_a + g * side)
    v_b = np.where(slide, np.where(held, together, e_b), e_b - h * side)
    return v_a, v_b


def pair_velocity(e_a: float, e_b: float, g: float, h: float) -> tuple[float, float]:
    """:func:`pair_velocities` of one pair, in floats: the same operations in the same order
    (so the same numbers), after :func:`contact_velocities`' first rule - constant terms that
    are equal keep the contact (``v = e``).  The event loop's answer for the group an event
    forms, which is most often such a pair."""
    if e_a == e_b:
        return e_a, e_b
    apart = e_b - e_a
    tolerance = 8.0 * _EPS * (abs(e_a) + abs(e_b) + g + h)
    if not abs(apart) <= g + h + tolerance:
        side = 1.0 if apart > 0 else -1.0
        return e_a + g * side, e_b - h * side
    if not g + h > 0:
        return e_a, e_b
    together = (h * e_a + g * e_b) / (g + h)
    low, high = max(e_a - g, e_b - h), min(e_a + g, e_b + h)
    if not low <= high:  # as pair_velocities: inside the smaller agent's own interval
        low, high = (e_a - g, e_a + g) if abs(e_a) + g <= abs(e_b) + h else (e_b - h, e_b + h)
    together = min(max(together, low), high)
    return together, together


def _polish(
    external: FloatArray,
    contacts: list[Contact],
    structure: NDArray[np.int8],
    least_separation: bool = False,
) -> FloatArray | None:
    """With each contact's side fixed (+1 apart upwards, -1 downwards, 0 sliding), the
    velocities solve an LP: the tie-break ``min sum |v - e|`` under the dynamics.  Solved by
    HiGHS's simplex with tight tolerances, so that sliding agents move at exactly one speed
    (the MILP's big-M tolerances would leave ~1e-8 errors).

    ``least_separation``: first the least total separation ``sum |d|`` under the sides (an LP),
    then the tie-break among the velocities that keep it (to the LPs' tolerance), so that the
    tie-break never trades the convention's first level for its second: a contact the MILP
    left at rate zero slides, and sliding can move its agents apart more elsewhere."""
    m, p = external.size, len(contacts)
    matrix, rows, columns = _polish_program(external, contacts, structure)
    motion = np.concatenate([np.zeros(m), np.ones(m), np.zeros(p)])
    apart = np.flatnonzero(structure)
    if least_separation and apart.size:
        # the separating contacts' rows -side d <= -side shift come first among the inequalities
        first = int(np.count_nonzero(rows[0] > -np.inf))
        spread = -matrix[first : first + apart.size].sum(axis=0)  # sum side d, less a constant
        x = solve_program(spread, matrix, rows, columns)
        if x is None:
            return None
        bound = float(spread @ x) + LP_TOLERANCE * (1.0 + float(np.abs(spread @ x)))
        matrix = np.vstack([matrix, spread])
        rows = (np.append(rows[0], -np.inf), np.append(rows[1], bound))
    x = solve_program(motion, matrix, rows, columns)
    return None if x is None else x[:m]


def _polish_program(
    external: FloatArray, contacts: list[Contact], structure: NDArray[np.int8]
) -> tuple[FloatArray, tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]:
    """The constraints of :func:`_polish` over (v, r, s): the dynamics and sliding contacts
    (equalities), the separating contacts' sides, then ``r >= |v - e|`` (inequalities)."""
    m, p = external.size, len(contacts)
    nvar = 2 * m + p  # v, r, s
    a_eq, b_eq, a_ub, b_ub = [], [], [], []
    for a in range(m):
        row = np.zeros(nvar)
        row[a] = 1.0
        for c, con in enumerate(contacts):
            if con.agent == a:
                row[2 * m + c] -= con.gain
            if con.other == a:
                row[2 * m + c] += con.gain_back
        a_eq.append(row)
        b_eq.append(external[a])
    for c, con in enumerate(contacts):
        d = np.zeros(nvar)  # d = v_other (or slope) - v_agent
        d[con.agent] = -1.0
        shift = -con.slope
        if con.other >= 0:
            d[con.other] += 1.0
            shift = 0.0
        if structure[c] == 0:
            a_eq.append(d)
            b_eq.append(shift)
        else:
            a_ub.append(-structure[c] * d)  # structure * d >= 0
            b_ub.append(-structure[c] * shift)
    for a in range(m):
        for sign in (1.0, -1.0):  # r >= +-(v - e)
            row = np.zeros(nvar)
            row[a], row[m + a] = sign, -1.0
            a_ub.append(row)
            b_ub.append(sign * external[a])
    lower = np.concatenate(
        [np.full(m, -np.inf), np.zeros(m), np.where(structure == 0, -1.0, structure)]
    )
    upper = np.concatenate(
        [np.full(m, np.inf), np.full(m, np.inf), np.where(structure == 0, 1.0, structure)]
    )
    row_low = np.concatenate([b_eq, np.full(len(b_ub), -np.inf)])
    return np.array(a_eq + a_ub), (row_low, np.array(b_eq + b_ub)), (lower, upper)


def _solve(
    external: FloatArray, contacts: list[Contact], big: float
) -> tuple[FloatArray, NDArray[np.int8]]:
    """The MILPs: minimise the separation ``sum |d|`` over consistent assignments, then the
    motion ``sum |v - e|`` over those that keep it (:func:`_least_motion`).  Returns the
    velocities and each contact's side (+1, -1, 0).  Variables: v (m), s, d+, d-, up, down
    (p each)."""
    # Long on purpose: the MILP of the sliding convention: variables, sign constraints and
    # objective are built together over the same index arrays.
    m, p = external.size, len(contacts)
    iv, is_, idp, idm, iu, iw = (
        np.arange(m),
        m + np.arange(p),
        m + p + np.arange(p),
        m + 2 * p + np.arange(p),
        m + 3 * p + np.arange(p),
        m + 4 * p + np.arange(p),
    )
    nvar = 5 * p + m
    rows: list[dict[int, float]] = []
    lo: list[float] = []
    hi: list[float] = []

    def add(coeffs: dict[int, float], low: float, high: float) -> None:
        rows.append(coeffs)
        lo.append(low)
        hi.append(high)

    dynamics: list[dict[int, float]] = [{int(iv[a]): 1.0} for a in range(m)]
    for c, con in enumerate(contacts):
        s = int(is_[c])
        dynamics[con.agent][s] = dynamics[con.agent].get(s, 0.0) - con.gain
        if con.other >= 0:
            dynamics[con.other][s] = dynamics[con.other].get(s, 0.0) + con.gain_back
            # d = v_other - v_agent = d+ - d-
            add(
                {
                    int(iv[con.other]): 1.0,
                    int(iv[con.agent]): -1.0,
                    int(idp[c]): -1.0,
                    int(idm[c]): 1.0,
                },
                0.0,
                0.0,
            )
        else:
            # d = slope - v_agent = d+ - d-
            add(
                {int(iv[con.agent]): -1.0, int(idp[c]): -1.0, int(idm[c]): 1.0},
                -con.slope,
                -con.slope,
            )
        add({int(idp[c]): 1.0, int(iu[c]): -big}, -np.inf, 0.0)  # d+ > 0 only if up
        add({int(idm[c]): 1.0, int(iw[c]): -big}, -np.inf, 0.0)  # d- > 0 only if down
        add({int(iu[c]): 1.0, int(iw[c]): 1.0}, -np.inf, 1.0)  # not both
        add({s: 1.0, int(iu[c]): -2.0}, -1.0, np.inf)  # up   => s = +1
        add({s: 1.0, int(iw[c]): 2.0}, -np.inf, 1.0)  # down => s = -1
    for a in range(m):
        add(dynamics[a], float(external[a]), float(external[a]))
    cost = np.zeros(nvar)
    cost[idp] = cost[idm] = 1.0
    matrix = np.zeros((len(rows), nvar))  # a few dozen rows: dense is cheapest to build
    for r, coeffs in enumerate(rows):
        for col, val in coeffs.items():
            matrix[r, col] = val
    lower = np.full(nvar, -np.inf)
    upper = np.full(nvar, np.inf)
    lower[is_], upper[is_] = -1.0, 1.0
    lower[np.concatenate([idp, idm])] = 0.0
    lower[np.concatenate([iu, iw])], upper[np.concatenate([iu, iw])] = 0.0, 1.0
    integrality = np.zeros(nvar)
    integrality[np.concatenate([iu, iw])] = 1
    program = (cost, matrix, (np.array(lo), np.array(hi)), (lower, upper), integrality == 1)
    x = _milp(program)
    if x is None:
        raise ContactError("no consistent sliding velocities: HiGHS found no optimal pattern")
    bound = float(x[idp].sum() + x[idm].sum()) + 1e-9 * big
    moved = _milp(_least_motion(program, iv, np.concatenate([idp, idm]), bound, external))
    if moved is not None:  # the second level over every consistent pattern, not one of them
        x = moved[:nvar]
    side = np.where(x[iu] > 0.5, 1, np.where(x[iw] > 0.5, -1, 0)).astype(np.int8)
    # a contact marked "apart" whose rate is zero slides
    side[np.abs(x[idp] - x[idm]) <= 1e-9 * big] = 0
    return np.asarray(x[iv], dtype=np.float64), side


Program = tuple[
    FloatArray, FloatArray, tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray],
    NDArray[np.bool_],
]  # fmt: skip


def _milp(program: Program) -> FloatArray | None:
    """HiGHS's MILP, again without presolve when presolve fails (it can misjudge big-M rows
    beside small gains)."""
    x = solve_program(*program, kind="milp")
    return x if x is not None else solve_program(*program, kind="milp without presolve")


def _least_motion(
    program: Program, iv: NDArray[np.intp], apart: NDArray[np.intp], bound: float,
    external: FloatArray,
) -> Program:  # fmt: skip
    """:func:`_solve`'s MILP for the convention's second level: variables ``r`` (m) appended
    with ``r >= |v - e|``, the separation columns ``apart`` summing to at most ``bound``, and
    the cost ``sum r``.  The first level leaves every consistent pattern of least separation
    open; choosing among them by least motion, not by whichever the first MILP returned, makes
    the answer a function of the group (the same for numbers equal to rounding)."""
    cost, matrix, (low, high), (lower, upper), integer = program
    m, n = iv.size, cost.size
    extra = np.zeros((1 + 2 * m, n + m))
    extra[0, apart] = 1.0
    extra[1 + 2 * np.arange(m), iv], extra[1 + 2 * np.arange(m), n + np.arange(m)] = 1.0, -1.0
    extra[2 + 2 * np.arange(m), iv], extra[2 + 2 * np.arange(m), n + np.arange(m)] = -1.0, -1.0
    limits = np.concatenate([[bound], np.column_stack([external, -external]).ravel()])
    return (
        np.concatenate([np.zeros(n), np.ones(m)]),
        np.vstack([np.hstack([matrix, np.zeros((matrix.shape[0], m))]), extra]),
        (np.concatenate([low, np.full(1 + 2 * m, -np.inf)]), np.concatenate([high, limits])),
        (np.concatenate([lower, np.zeros(m)]), np.concatenate([upper, np.full(m, np.inf)])),
        np.concatenate([integer, np.zeros(m, dtype=bool)]),
    )
