"""Cost weights: the one check that a Q is symmetric positive semidefinite and an R positive
definite (report (22); the LQ games of :mod:`optcoord.optimal.games.lq_games`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.errors import DimensionError
from optcoord.model.problem import COST_FORMS

__all__ = [
    "CostWeights",
    "Weights",
    "check_cost_weights",
    "check_weight",
    "per_agent_weights",
    "per_link_weights",
    "read_cost_weights",
    "square_weight",
]

FloatArray = NDArray[np.float64]
Weights = ArrayLike | Sequence[ArrayLike] | Mapping[tuple[int, int], ArrayLike]


def square_weight(value: ArrayLike, size: int) -> FloatArray:
    """A number w as w I (size x size), a matrix as given."""
    w = np.asarray(value, dtype=np.float64)
    return w * np.eye(size) if w.ndim == 0 else np.atleast_2d(w)


def check_weight(w: FloatArray, key: str, size: int, *, definite: bool) -> FloatArray:
    """``w`` if it is ``size x size``, finite, symmetric and positive semidefinite (positive
    definite when ``definite``), relative tolerance 1e-12.

    Raises
    ------
    DimensionError
        Naming ``key`` and what was expected (with the smallest eigenvalue when it is the
        definiteness that fails).
    """
    if w.shape != (size, size):
        raise DimensionError(f"{key}: expected a {size} x {size} matrix, got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise DimensionError(f"{key}: expected finite numbers")
    scale = 1e-12 * (1.0 + (float(np.abs(w).max()) if size else 0.0))
    if not np.allclose(w, w.T, rtol=0, atol=scale):
        raise DimensionError(f"{key}: expected a symmetric matrix")
    low = float(np.linalg.eigvalsh(0.5 * (w + w.T)).min()) if size else 1.0
    if (definite and low <= scale) or low < -scale:
        what = "positive definite" if definite else "positive semidefinite"
        raise DimensionError(f"{key}: expected {what} (smallest eigenvalue {low:.3g})")
    return w


def per_agent_weights(value: Weights, sizes: Sequence[int], key: str) -> tuple[FloatArray, ...]:
    """One number or matrix for every agent, or a list/tuple of one per agent."""
    if isinstance(value, (list, tuple)):
        if len(value) != len(sizes):
            raise DimensionError(
                f"{key}: expected {len(sizes)} weights (one per agent), got {len(value)}"
            )
        return tuple(square_weight(v, s) for v, s in zip(value, sizes, strict=True))
    return tuple(square_weight(value, s) for s in sizes)  # type: ignore[arg-type]


def per_link_weights(
    value: Weights, pairs: Sequence[tuple[int, int]], sizes: Sequence[int], key: str
) -> dict[tuple[int, int], FloatArray]:
    """One number or matrix for every link (i, j), or a dict per link (sizes[j] square)."""
    if isinstance(value, Mapping):
        out = {(int(i), int(j)): square_weight(v, sizes[int(j)]) for (i, j), v in value.items()}
        if not set(out) <= set(pairs):
            raise DimensionError(f"{key}: weights for links that `links` does not have")
        return out
    return {p: square_weight(value, sizes[p[1]]) for p in pairs}  # type: ignore[arg-type]


def check_cost_weights(
    q: Mapping[tuple[int, int], FloatArray],
    q_agent: Sequence[FloatArray],
    q_leader: FloatArray,
    r: Sequence[FloatArray],
    r_cross: Mapping[tuple[int, int], FloatArray],
    n: int,
    m_of: Sequence[int],
) -> None:
    """Every Q symmetric positive semidefinite, every R_i positive definite, every R_ij
    positive semidefinite (:func:`check_weight` naming each: ``q[i,j]``, ``q[i]``,
    ``q_leader``, ``r[i]``, ``r_cross[i,j]``)."""
    for (i, j), w in q.items():
        check_weight(w, f"q[{i},{j}]", n, definite=False)
    for i, w in enumerate(q_agent):
        check_weight(w, f"q[{i}]", n, definite=False)
    check_weight(q_leader, "q_leader", n, definite=False)
    for i, w in enumerate(r):
        check_weight(w, f"r[{i}]", m_of[i], definite=True)
    for (i, j), w in r_cross.items():
        check_weight(w, f"r_cross[{i},{j}]", m_of[j], definite=False)


@dataclass(frozen=True)
class CostWeights:
    """The validated weights of one network cost (see :func:`read_cost_weights`)."""

    links: NDArray[np.bool_]
    q: dict[tuple[int, int], FloatArray]
    q_agent: tuple[FloatArray, ...]
    q_leader: FloatArray
    r: tuple[FloatArray, ...]
    r_cross: dict[tuple[int, int], FloatArray]
    pinning: FloatArray


def read_cost_weights(
    links: ArrayLike,
    n: int,
    m_of: Sequence[int],
    *,
    form: str,
    q: Weights,
    r: Weights,
    q_leader: ArrayLike | None,
    r_cross: Weights | None,
    pinning: ArrayLike | None,
) -> CostWeights:
    """The weights of a network cost of the given form, read and checked.

    ``q``: ``report`` - a number or n x n matrix for every link, or a dict (i, j) -> weight
    for every link; ``graphical_game`` - one for every agent, or a list of one per agent.
    ``r``: one for every agent, or a list of one per agent.  ``q_leader`` defaults to the
    uniform ``q``, else I; ``r_cross`` (R_ij) to none; ``pinning`` (b_i0) to zeros.

    Raises
    ------
    DimensionError
        For a shape that does not fit or a weight that is not symmetric positive semidefinite
        (Q, R_ij) or positive definite (R_i), naming it.
    """
    big_n = len(m_of)
    s = np.asarray(links) != 0
    if s.shape != (big_n, big_n):
        raise DimensionError(f"links: expected a {big_n} x {big_n} matrix, got {s.shape}")
    if form not in COST_FORMS:
        raise DimensionError(f"form: expected one of {', '.join(COST_FORMS)}, got {form!r}")
    np.fill_diagonal(s, False)
    pairs = [(int(i), int(j)) for i, j in np.argwhere(s)]
    if form == "report":
        q_link = per_link_weights(q, pairs, [n] * big_n, "q")
        if sorted(q_link) != pairs:
            raise DimensionError("q: expected one weight per link of `links`")
        q_agent: tuple[FloatArray, ...] = ()
    else:
        q_link, q_agent = {}, per_agent_weights(q, [n] * big_n, "q")
    uniform = not isinstance(q, (Mapping, list, tuple))
    q0 = square_weight(q_leader if q_leader is not None else (q if uniform else 1.0), n)  # type: ignore[arg-type]
    r_agent = per_agent_weights(r, m_of, "r")
    cross = {} if r_cross is None else per_link_weights(r_cross, pairs, m_of, "r_cross")
    check_cost_weights(q_link, q_agent, q0, r_agent, cross, n, m_of)
    pin = np.zeros(big_n) if pinning is None else np.asarray(pinning, dtype=np.float64)
    if pin.shape != (big_n,) or not np.all(np.isfinite(pin)) or np.any(pin < 0):
        raise DimensionError(f"pinning: expected {big_n} numbers >= 0")
    return CostWeights(s, q_link, q_agent, q0, r_agent, cross, pin)
