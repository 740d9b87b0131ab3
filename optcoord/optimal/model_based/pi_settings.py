"""The settings of policy iteration (Algorithm 1): a module of its own, so that the policy
evaluation (:mod:`optcoord.optimal.model_based.evaluation`) and the iteration
(:mod:`optcoord.optimal.model_based.policy_iteration`) both read them without importing each
other."""

from __future__ import annotations

from dataclasses import dataclass

from optcoord.optimal.names import PI_METHODS

__all__ = ["INTEGRALS", "UPDATES", "PISettings"]

UPDATES = ("least_squares", "kaczmarz")
"""The weight updates: least squares (38) or Kaczmarz sweeps (31)."""

INTEGRALS = ("exact", "trapezoid")
"""How the integrals over an interval are taken: CVODES, or the trapezoid rule."""


@dataclass(frozen=True)
class PISettings:
    """Settings of :func:`~optcoord.optimal.model_based.policy_iteration.policy_iteration`.

    Attributes
    ----------
    method : ``model`` or ``data``
    samples : int
        ``model``: sample states; ``data``: closed-loop trajectories (one interval each
        unless ``intervals`` > 1).
    intervals : int
        ``data``: consecutive intervals of length ``period`` per trajectory.
    period : float
        T of (33).
    box : float
        Sample states uniformly in ``[-box, box]`` per coordinate (around the leader).
    update : ``least_squares`` (38) or ``kaczmarz`` (31)
    integral : ``exact`` (CVODES) or ``trapezoid`` (``steps`` samples per interval)
    steps : int
    epsilon : float
        Stop when ``max_i ||theta_{l+1} - theta_l||^2 <= epsilon``.
    max_iterations : int
    probing : float
        ``data``: amplitude of the probing signal (a sum of four sinusoids with random phases)
        added to every input while the data are collected (exact integrals only); biases the
        evaluation by O(probing^2).
    rank_tolerance : float
        Relative threshold on the singular values of Xi for its rank (the rank of Xi^T Xi).
    evaluation_tolerance : float
        The policy evaluation counts as solved when ``|Xi theta - z| / |z|`` is at most this at
        the last iterate; Kaczmarz sweeps stop when their estimated distance to the fixed point
        of a sweep, relative to ``1 + |theta|``, is at most this and ``sqrt(epsilon) / 10``.
    max_sweeps : int
        Kaczmarz: sweeps over the samples before the estimate is declared ``stalled``.
    seed : int
    """

    method: str = "model"
    samples: int = 200
    intervals: int = 1
    period: float = 0.2
    box: float = 1.0
    update: str = "least_squares"
    integral: str = "exact"
    steps: int = 20
    epsilon: float = 1e-14
    max_iterations: int = 30
    probing: float = 0.0
    rank_tolerance: float = 1e-12
    evaluation_tolerance: float = 1e-6
    max_sweeps: int = 2000
    seed: int = 0

    def __post_init__(self) -> None:
        for name, value, allowed in (
            ("method", self.method, PI_METHODS),
            ("update", self.update, UPDATES),
            ("integral", self.integral, INTEGRALS),
        ):
            if value not in allowed:
                raise ValueError(f"{name}: unknown {value!r}; known: {', '.join(allowed)}")
        if self.samples < 1 or self.intervals < 1 or self.steps < 1 or self.max_iterations < 1:
            raise ValueError("samples, intervals, steps and max_iterations must be >= 1")
        if not (self.period > 0 and self.box > 0 and self.epsilon > 0):
            raise ValueError("period, box and epsilon must be > 0")
        if not (self.evaluation_tolerance > 0 and self.max_sweeps >= 1):
            raise ValueError("evaluation_tolerance must be > 0 and max_sweeps >= 1")
