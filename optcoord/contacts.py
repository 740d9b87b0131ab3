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
``sum_l |v_l - e_l|``).  The consistency rule is a complementarity condition, so the selection is
a small mixed-integer linear program, solved by HiGHS through :func:`scipy.optimize.milp`.

``sgn(0) = 0`` itself (report (12)) is what a term contributes at an isolated instant of
equality that is not a contact in this sense - for example the fixed-step integrator uses it
literally.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.optimize import Bounds, LinearConstraint, milp

__all__ = ["Contact", "ContactError", "contact_velocities"]

FloatArray = NDArray[np.float64]


class ContactError(RuntimeError):
    """HiGHS found no consistent velocity assignment (should not happen: one always exists)."""


@dataclass(frozen=True)
class Contact:
    """One sliding surface.

    ``agent`` meets either another agent of the group (``other`` >= 0, zero delay) or an
    exogenous signal of known slope (``other = -1``, a delayed neighbour value).

    Attributes
    ----------
    agent, other : int
        Local indices; ``other = -1`` for an exogenous signal.
    gain : float
        ``alpha_{agent, other}`` (0 when only ``other`` listens to ``agent``).
    gain_back : float
        ``alpha_{other, agent}`` for a shared undelayed surface, else 0.
    slope : float
        The exogenous signal's slope (``other = -1`` only).
    """

    agent: int
    other: int
    gain: float
    gain_back: float = 0.0
    slope: float = 0.0


def contact_velocities(external: FloatArray, contacts: list[Contact]) -> FloatArray:
    """Velocities of a group of agents in contact, by the rules of the module docstring.

    Parameters
    ----------
    external : (m,) ndarray
        ``e_l``: the sum of the terms of agent l that are not contacts.
    contacts : list of Contact

    Returns
    -------
    (m,) ndarray
        The velocities ``v_l``.
    """
    m, p = external.size, len(contacts)
    if p == 0:
        return external.copy()
    if m == 1 and all(c.other < 0 for c in contacts):
        return np.array([_single_agent(float(external[0]), contacts)])
    scale = float(np.abs(external).max(initial=0.0)) + sum(
        abs(c.gain) + abs(c.gain_back) + abs(c.slope) for c in contacts
    )
    big = 4.0 * scale + 1.0
    v, spread = _solve(external, contacts, big, None)
    try:  # the tie-break; its cap leaves room for HiGHS's feasibility tolerances
        v, _ = _solve(external, contacts, big, spread * (1 + 1e-7) + 1e-7 * big)
    except ContactError:
        pass  # keep the least-separation solution of the first stage
    return v


def _single_agent(external: float, contacts: list[Contact]) -> float:
    """One agent meeting exogenous signals: the unique v with
    ``v - e in sum_c a_c Sgn(q_c - v)`` (the left side increases, the right side decreases)."""
    slopes = np.array([c.slope for c in contacts])
    gains = np.array([c.gain for c in contacts])
    levels = np.unique(slopes)
    for i, q in enumerate(levels):
        above = gains[slopes > q].sum() - gains[slopes < q].sum()
        here = gains[slopes == q].sum()
        if external + above - here <= q <= external + above + here:
            return float(q)  # slides along the signals of slope q
        if i == 0 and external + above + here < q:
            return float(external + above + here)  # below every signal
        nxt = levels[i + 1] if i + 1 < levels.size else np.inf
        between = external + gains[slopes > q].sum() - gains[slopes <= q].sum()
        if q < between < nxt:
            return float(between)
    raise ContactError("no consistent sliding velocity for a single agent")  # pragma: no cover


def _solve(external: FloatArray, contacts: list[Contact], big: float, spread_cap: float | None
           ) -> tuple[FloatArray, float]:
    """One MILP: minimise separation (``spread_cap`` None) or, within a separation cap, the
    distance of v from e.  Variables: v (m), s, d+, d-, up, down (p each), r (m)."""
    m, p = external.size, len(contacts)
    iv, is_, idp, idm, iu, iw, ir = (np.arange(m), m + np.arange(p), m + p + np.arange(p),
                                     m + 2 * p + np.arange(p), m + 3 * p + np.arange(p),
                                     m + 4 * p + np.arange(p), m + 5 * p + np.arange(m))
    nvar = 5 * p + 2 * m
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
            add({int(iv[con.other]): 1.0, int(iv[con.agent]): -1.0, int(idp[c]): -1.0,
                 int(idm[c]): 1.0}, 0.0, 0.0)
        else:
            # d = slope - v_agent = d+ - d-
            add({int(iv[con.agent]): -1.0, int(idp[c]): -1.0, int(idm[c]): 1.0},
                -con.slope, -con.slope)
        add({int(idp[c]): 1.0, int(iu[c]): -big}, -np.inf, 0.0)      # d+ > 0 only if up
        add({int(idm[c]): 1.0, int(iw[c]): -big}, -np.inf, 0.0)      # d- > 0 only if down
        add({int(iu[c]): 1.0, int(iw[c]): 1.0}, -np.inf, 1.0)         # not both
        add({s: 1.0, int(iu[c]): -2.0}, -1.0, np.inf)                 # up   => s = +1
        add({s: 1.0, int(iw[c]): 2.0}, -np.inf, 1.0)                  # down => s = -1
    for a in range(m):
        add(dynamics[a], float(external[a]), float(external[a]))
        add({int(ir[a]): 1.0, int(iv[a]): -1.0}, -float(external[a]), np.inf)  # r >= v - e
        add({int(ir[a]): 1.0, int(iv[a]): 1.0}, float(external[a]), np.inf)   # r >= e - v
    cost = np.zeros(nvar)
    if spread_cap is None:
        cost[idp] = cost[idm] = 1.0
    else:
        cost[ir] = 1.0
        add({int(i): 1.0 for i in np.concatenate([idp, idm])}, -np.inf, spread_cap)
    matrix = sp.lil_array((len(rows), nvar))
    for r, coeffs in enumerate(rows):
        for col, val in coeffs.items():
            matrix[r, col] = val
    lower = np.full(nvar, -np.inf)
    upper = np.full(nvar, np.inf)
    lower[is_], upper[is_] = -1.0, 1.0
    lower[np.concatenate([idp, idm, ir])] = 0.0
    lower[np.concatenate([iu, iw])], upper[np.concatenate([iu, iw])] = 0.0, 1.0
    integrality = np.zeros(nvar)
    integrality[np.concatenate([iu, iw])] = 1
    result = milp(cost, constraints=LinearConstraint(matrix.tocsr(), lo, hi),
                  bounds=Bounds(lower, upper), integrality=integrality,
                  options={"mip_rel_gap": 0.0})
    if result.x is None:
        raise ContactError(f"no consistent sliding velocities: {result.message}")
    x = result.x
    return np.asarray(x[iv], dtype=np.float64), float(x[idp].sum() + x[idm].sum())
