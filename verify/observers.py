"""The observer-gain conditions of Theorem 5 (formation paper's observer Theorem 1, (12)-(13)).

Each robot i estimates the leader's state with a finite-time observer driven by
``sum_j alpha_ij sgn(est_j - est_i) + b_i alpha_i0 sgn(q_0 - est_i)``.  The estimates converge
when, at every instant, every robot's total observer gain
``sum_j alpha_ij + b_i alpha_i0`` exceeds the bound d on the leader's rates (report
(68)-(70)); a robot with no informed neighbour at an instant has total 0 and violates it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from verify.inputs import InvalidInput
from verify.verdict import Verdict

__all__ = ["CONDITION", "check_observer_gains"]

CONDITION = "observer gains (12)-(13)"


def check_observer_gains(
    alpha: ArrayLike, alpha0: ArrayLike, sees_leader: ArrayLike, bound: float
) -> Verdict:
    """Every robot's total observer gain exceeds d at every instant.

    Parameters
    ----------
    alpha : (N, N) or (K, N, N) array_like
        ``alpha[k, i, j]``: robot i's gain on robot j's estimate at instant k (the diagonal is
        not a link and is ignored); non-negative.
    alpha0 : (N,) or (K, N) array_like
        Gains on the leader.
    sees_leader : (N,) array_like of bool
        ``b_i0 > 0``.
    bound : float
        d, the bound on the leader's rates.

    Returns
    -------
    Verdict
        ``margin`` is the smallest total minus d; the counterexample names the first instant
        and robot where the total is not above d.

    Examples
    --------
    >>> v = check_observer_gains([[0, 0], [0.3, 0]], [0.3, 0], [True, False], 0.2)
    >>> v.holds, round(v.margin, 12)
    (True, 0.1)
    """
    a = np.asarray(alpha, dtype=np.float64)
    a = a[None] if a.ndim == 2 else a
    if a.ndim != 3 or a.shape[1] != a.shape[2]:
        raise InvalidInput(f"alpha: expected (N, N) or (K, N, N), got shape {a.shape}")
    k, n, _ = a.shape
    a0 = np.broadcast_to(np.asarray(alpha0, dtype=np.float64), (k, n))
    sees = np.asarray(sees_leader, dtype=bool)
    if sees.shape != (n,):
        raise InvalidInput(f"sees_leader: expected {n} entries, got shape {sees.shape}")
    if not (np.isfinite(a).all() and np.isfinite(a0).all() and np.isfinite(bound)):
        raise InvalidInput("alpha, alpha0, bound: expected finite numbers")
    if (a < 0).any() or (a0 < 0).any():
        raise InvalidInput("alpha, alpha0: gains must be non-negative")
    off = a * (1 - np.eye(n))
    total = off.sum(axis=2) + np.where(sees, a0, 0.0)  # (K, N)
    slack = total - bound
    margin = float(slack.min())
    bad = np.argwhere(slack <= 0)
    if bad.size == 0:
        return Verdict(
            CONDITION,
            True,
            margin,
            0.0,
            {"instants": k, "smallest_total": float(total.min())},
            None,
            f"every total observer gain exceeds d = {bound:g} at all {k} instant(s) "
            f"(smallest {total.min():.3g})",
        )
    when, who = (int(v) for v in bad[0])
    violating = int((slack <= 0).any(axis=1).sum())
    return Verdict(
        CONDITION,
        False,
        margin,
        0.0,
        None,
        {
            "instant": when,
            "agent": who,
            "total": float(total[when, who]),
            "bound": float(bound),
            "instants_violating": violating,
        },
        f"instant {when}, robot {who}: total observer gain {total[when, who]:.3g} <= d = "
        f"{bound:g} ({violating} of {k} instants violate (12)-(13))",
    )
