"""Settings of the Theorem 1/2 gain synthesis (:mod:`optcoord.consensus.gains`): the
objective, margin, actuator limit and the per-link caps, lower bounds and weights."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from optcoord.consensus.names import GAIN_METHODS, OBJECTIVES
from optcoord.errors import DimensionError

__all__ = ["METHODS", "GainSettings", "LinkValues"]

FloatArray = NDArray[np.float64]

METHODS = GAIN_METHODS
"""``auto``: the closed form where one exists (balanced, fastest), else the formula
(:data:`optcoord.consensus.names.GAIN_METHODS`)."""


class LinkValues:
    """A per-link setting (cap, lower bound, weight): one number for every link, or an (N, N)
    matrix; read on the links of an instant only, so a scalar never becomes N x N."""

    def __init__(self, value: Any, n: int, name: str, *, minimum: float, strict: bool) -> None:
        arr = np.asarray(value, dtype=np.float64)
        if arr.ndim != 0 and arr.shape != (n, n):
            raise DimensionError(
                f"{name}: expected one number or an {n} x {n} matrix, got {arr.shape}"
            )
        bad = np.isnan(arr) | (arr <= minimum if strict else arr < minimum)
        if np.any(bad):
            i, j = np.argwhere(np.atleast_2d(bad))[0]
            op = ">" if strict else ">="
            got = arr if arr.ndim == 0 else arr[i, j]
            raise DimensionError(f"{name}[{i}][{j}]: expected a number {op} {minimum:g}, got {got}")
        self.value = arr
        self.is_zero = arr.ndim == 0 and float(arr) == 0.0
        self.is_scalar = arr.ndim == 0

    def on(self, rows: NDArray[np.intp], cols: NDArray[np.intp]) -> FloatArray:
        """The values of the links ``(rows[e], cols[e])``."""
        if self.value.ndim == 0:
            return np.full(rows.size, float(self.value))
        return np.asarray(self.value[rows, cols], dtype=np.float64)


@dataclass(frozen=True)
class GainSettings:
    """Settings of the gain synthesis.

    Attributes
    ----------
    objective : str
        One of :data:`~optcoord.consensus.names.OBJECTIVES`.
    margin : float
        Keep ``sum_j alpha_lj <= (1 - margin) B_l``; in (0, 1).
    equal_gain : float
        Total gain of an agent in case 1 (equal to all its neighbours); > 0.
    u_max : float
        Actuator limit ``sum_j alpha_lj <= u_max``; > 0, default unlimited.
    link_cap : float or (N, N) array_like
        Per-link caps ``alpha_lj <= cap_lj`` (> 0; inf for none).
    link_lower : float or (N, N) array_like
        Per-link lower bounds ``alpha_lj >= lower_lj`` on present links (balanced, fastest).
    link_weights : float or (N, N) array_like
        Positive link weights ``w_lj`` of the objectives.
    method : str
        One of :data:`METHODS`.
    exclude_ties : bool
        ``balanced``/``fastest``: give zero gain to a link whose neighbour value equals the
        agent's at t_k (in every coordinate), unless the agent is in case 1.  Such a term is
        ``sgn(0) = 0`` at t_k but resists as soon as the agent moves: with equal gains it
        cancels the pull of the other neighbours and the agent sticks (a Filippov equilibrium
        that is not consensus; see docs/sign-consensus.md).  The proof of Theorem 1 (its (21))
        assumes tied neighbours do not resist; zero gains on them are allowed by (13)-(15).
    tie_tolerance : float
        Values within ``tie_tolerance * (1 + max |x|)`` count as equal (cases 1-3, ties).
    """

    objective: str = "balanced"
    margin: float = 0.05
    equal_gain: float = 1.0
    u_max: float = math.inf
    link_cap: Any = math.inf
    link_lower: Any = 0.0
    link_weights: Any = 1.0
    method: str = "auto"
    exclude_ties: bool = True
    tie_tolerance: float = 1e-12

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise ValueError(
                f"objective: unknown {self.objective!r}; known: {', '.join(OBJECTIVES)}"
            )
        if self.method not in METHODS:
            raise ValueError(f"method: unknown {self.method!r}; known: {', '.join(METHODS)}")
        if self.method == "lp" and self.objective not in ("balanced", "fastest"):
            raise ValueError(f"method: objective {self.objective!r} is a formula, not an LP")
        if not (0.0 < self.margin < 1.0):
            raise ValueError(f"margin: expected a number in (0, 1), got {self.margin}")
        if not (math.isfinite(self.equal_gain) and self.equal_gain > 0):
            raise ValueError(f"equal_gain: expected a finite number > 0, got {self.equal_gain}")
        if not (0.0 <= self.tie_tolerance < 1e-3):
            raise ValueError(
                f"tie_tolerance: expected a number in [0, 1e-3), got {self.tie_tolerance}"
            )
        if math.isnan(self.u_max) or self.u_max <= 0:
            raise ValueError(f"u_max: expected a number > 0, got {self.u_max}")
