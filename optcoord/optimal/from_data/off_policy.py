"""Off-policy, model-free multiagent policy iteration from one recorded batch.

In the style of Jiang & Jiang (Automatica 2012) and its nonlinear-affine extension (Bian,
Jiang & Jiang 2014), carried to the multiagent cost (22).  The record was made under any
exploring behaviour inputs u; agent i evaluates the joint target policy mu^l and improves its
own, from the record alone: neither f nor g is used.

Along the record, with ``V_i = Phi_i^T theta_i`` over the states of i and its neighbours
(agents ``k`` in ``G_i = {i} u N_i``), ``x_k' = f_k + g_k mu_k + g_k (u_k - mu_k)`` and the
policy-evaluation equation ``grad V_i^T (f + g mu) = -r_i(x, mu_i)`` give, over each interval
``[t_a, t_b]``::

    theta_i^T (Phi_i(x_b) - Phi_i(x_a)) - sum_{k in G_i} int (u_k - mu_k)^T W_ik psi_i dt
        = -int r_i(x, mu_i) dt

with the unknown ``g_k^T dV_i/dx_k = W_ik psi_i(x)``: ``psi_i`` are the distinct monomials of
the basis's derivatives (for a polynomial basis; the derivatives themselves otherwise), exact
when g is constant.  Each iteration solves one least-squares problem per agent on the same
record, then sets every ``mu_i^{l+1} = -1/2 R_i^{-1} W_ii psi_i`` (report (30)/(39)), until
``max_i ||theta_i^{l+1} - theta_i^l||^2 <= epsilon``.

Excitation is diagnosed per agent and iteration: the rank of the regression against its
unknowns, its condition number, and the share of intervals that carry information (rows of
norm above 1e-12 of the largest).  A rank below the unknowns is ``excitation_lost`` with those
numbers.  Statuses (:data:`STATUSES`): ``converged``, ``max_iterations``, ``excitation_lost``,
numbers.  Statuses (:data:`STATUSES`): ``converged``, ``max_iterations``, ``excitation_lost``
(also when the noise covers a direction of the excitation), ``evaluation_inaccurate`` (the
weights stopped but the value is not known to ``evaluation_tolerance``).

**Noise.**  Measured states carry noise, and plain least squares on them is biased (a value
98% wrong at 2% noise).  When the record is noisy - ``state_noise`` given, or estimated from
the record (:mod:`optcoord.optimal.from_data.noise`) - it is smoothed (the same Savitzky-Golay
filter on states and inputs, exact for linear agents), the intervals overlap (a quarter
interval apart), and the equations' means and normal matrix are corrected for the noise the
filter leaves (:mod:`optcoord.optimal.from_data.errors_in_variables`).  The interval, and with
it the window of ``2 interval + 1`` samples, is chosen from the data: of ``noise_intervals``,
the one whose estimated error is smallest.

**Converged means accurate.**  At the last iteration every agent's equations give a
delete-one-block jackknife bound on the relative error of ``theta_i`` (``3 max sd / max
|theta|``, ``OffPolicyResult.error_estimate``); ``converged`` needs it within
``evaluation_tolerance`` - and, on a noise-free record, the relative residual too.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import casadi as ca
import numpy as np
import sympy
from numpy.typing import NDArray

from optcoord.errors import DimensionError, SpecError
from optcoord.model.records import Record
from optcoord.optimal.bases import Basis
from optcoord.optimal.from_data.errors_in_variables import BLOCKS
from optcoord.optimal.from_data.noise import Smoother, estimate_noise, noisy_columns, uniform_step
from optcoord.optimal.from_data.regression import NoisePlan, RecordRegression
from optcoord.optimal.ocp import OptimalControlProblem
from optcoord.optimal.quadrature import QUADRATURES
from optcoord.results import EmptyMapping, Result

__all__ = [
    "NO_NOISE",
    "STATUSES",
    "OffPolicyResult",
    "OffPolicySettings",
    "RecordRegression",
    "interval_edges",
    "noise_disagreement",
    "numeric_policy",
    "off_policy_iteration",
]

FloatArray = NDArray[np.float64]
Policy = Callable[[FloatArray], FloatArray]
"""A joint policy of one agent: stacked states (T, N n) -> inputs (T, m)."""

STATUSES = ("converged", "max_iterations", "excitation_lost", "evaluation_inaccurate")
"""Statuses of :class:`OffPolicyResult`; only ``converged`` is a success."""

NO_NOISE: Mapping[str, Any] = EmptyMapping("NO_NOISE")
"""The noise report of a result made without looking at the record's noise."""


@dataclass(frozen=True)
class OffPolicySettings:
    """Settings of :func:`off_policy_iteration`.

    Attributes
    ----------
    samples_per_interval : int or None
        Record steps per integration interval; even for ``simpson`` (its fourth order holds on
        an even number of steps: an odd one is refused).  None: 10 on a noise-free record, and
        chosen from ``noise_intervals`` on a noisy one (:attr:`interval`).
    quadrature : {"simpson", "trapezoid"}
        ``simpson`` by default: on the noise-free records of the docs (2-10 ms sampling, 10
        steps per interval) its bias is below 1e-5 relative, the trapezoid's about 1e-2.
    epsilon : float
        Stop when ``max_i ||theta_i^{l+1} - theta_i^l||^2 <= epsilon``.
    max_iterations : int
    evaluation_tolerance : float
        The largest estimated relative error of a ``converged`` value (``--tolerance``), and on
        a noise-free record the largest relative residual ``|A w - b| / |b|`` of its
        equations; above either the status is ``evaluation_inaccurate``.
    rank_tolerance : float
        Singular values below this fraction of the largest count as zero.
    state_noise : float or None
        The standard deviation of the noise on every recorded state (``--state-noise``);
        0: the record is exact (no smoothing, no corrections); None: estimated per state
        from the record (:func:`~optcoord.optimal.from_data.noise.estimate_noise`).
    noise_intervals : tuple of int
        The intervals tried on a noisy record when ``samples_per_interval`` is None.
    """

    samples_per_interval: int | None = None
    quadrature: str = "simpson"
    epsilon: float = 1e-12
    max_iterations: int = 30
    evaluation_tolerance: float = 1e-3
    rank_tolerance: float = 1e-10
    state_noise: float | None = None
    noise_intervals: tuple[int, ...] = (50, 100, 200, 400, 800)

    def __post_init__(self) -> None:
        for count in (self.interval, *self.noise_intervals):
            if count < 1:
                raise ValueError(f"samples_per_interval: expected >= 1, got {count}")
            if self.quadrature == "simpson" and count % 2:
                raise ValueError(
                    f"samples_per_interval: simpson needs an even number of steps per "
                    f"interval, got {count} (give an even count, or the trapezoid rule)"
                )
        if self.quadrature not in QUADRATURES:
            raise ValueError(f"quadrature: expected one of {', '.join(QUADRATURES)}")
        if not (0 < self.evaluation_tolerance < 1):
            raise ValueError(
                "evaluation_tolerance: expected a number in (0, 1), got "
                f"{self.evaluation_tolerance}"
            )
        if self.state_noise is not None and not (0 <= self.state_noise < float("inf")):
            raise ValueError(f"state_noise: expected a number >= 0, got {self.state_noise}")
        if not (self.epsilon > 0 and self.max_iterations >= 1):
            raise ValueError("epsilon > 0 and max_iterations >= 1 are needed")

    @property
    def interval(self) -> int:
        """The steps per interval on a noise-free record."""
        return 10 if self.samples_per_interval is None else self.samples_per_interval


@dataclass(frozen=True)
class OffPolicyResult(Result):
    """Learned weights with their diagnostics.

    Attributes
    ----------
    status, success, message
    theta : tuple of (P_i,) ndarray
        Value weights per agent, in the order of each basis.
    policy_weights : tuple of (m_i, len(psi_i)) ndarray
        ``W_ii``: ``mu_i = -1/2 R_i^{-1} W_ii psi_i(x)``.
    features : tuple of list of sympy.Expr
        ``psi_i`` per agent, in the basis's symbols.
    history : tuple of dict
        Per iteration: ``change`` and per agent ``rank``, ``unknowns``, ``condition``,
        ``informative_share``, ``residual`` (and, at the last, ``error_estimate``).
    iterations : int
    bases : tuple of Basis
    error_estimate : float
        The largest agent's jackknife bound on the relative error of its value weights
        (module docstring); infinite when no bound could be made.
    interval : int
        The steps per interval used.
    noise : mapping
        ``source`` (``given``/``estimated``), ``sigma`` per stacked state (the one used),
        ``seen`` (the record's own estimate, :func:`noise_disagreement` compares them),
        ``noisy``, and on a noisy record ``window`` and ``candidates`` (per interval tried:
        ``interval``, ``status``, ``error_estimate``).
    """

    STATUSES: ClassVar[tuple[str, ...]] = STATUSES
    SUCCESSES: ClassVar[frozenset[str] | None] = frozenset({"converged"})

    theta: tuple[FloatArray, ...]
    policy_weights: tuple[FloatArray, ...]
    features: tuple[list[sympy.Expr], ...]
    history: tuple[dict[str, Any], ...]
    iterations: int
    bases: tuple[Basis, ...] = field(default=())
    error_estimate: float = float("inf")
    interval: int = 0
    noise: Mapping[str, Any] = field(default=NO_NOISE)


def off_policy_iteration(
    record: Record,
    ocp: OptimalControlProblem,
    bases: Sequence[Basis],
    initial: Sequence[Policy],
    settings: OffPolicySettings | None = None,
    *,
    multipliers: Sequence[Sequence[sympy.Expr]] = (),
    on_interval: Callable[[int, float], None] | None = None,
) -> OffPolicyResult:
    """Learn V_i and mu_i of every agent from ``record`` (module docstring).

    Parameters
    ----------
    record : Record
        Made under any exploring inputs; checked against the network's agents and sizes.
        On a noisy record every episode must be uniformly sampled.
    ocp : NetworkOCP
        Only its topology, costs (22) and static leader are read - never f or g.
    bases : sequence of Basis
        One value basis per agent (:func:`optcoord.optimal.bases.make_basis`).
    initial : sequence of callables
        The initial target policy of each agent on stacked states (T, N n) -> (T, m_i); it
        should be admissible (the learner cannot check that without a model).
    settings : OffPolicySettings, optional
    multipliers : sequence of sequences of sympy.Expr, optional
        Per agent (or empty for none), functions h(x) in its basis's symbols
        (``sympy.Symbol("x0_0", real=True)``, ...) for an input matrix g that depends on the
        state: psi_i then also holds every monomial times every h, so ``g^T dV/dx`` is
        representable (the converse-HJB agent's ``g = (0, cos(2 x1) + 2)`` needs
        ``cos(2 x1)``).  Expressions, never strings: nothing is parsed or evaluated here.
    on_interval : callable, optional
        On a noisy record, called after each interval tried with the interval and its error
        estimate (a progress bar's hook).

    Raises
    ------
    DimensionError
        For multipliers that do not fit the problem.
    SpecError
        For a record that does not fit the problem, or a noisy one that is not uniformly
        sampled or whose episodes are too short for the smallest interval tried.
    """
    s = settings or OffPolicySettings()
    if multipliers and len(multipliers) != ocp.n_agents:
        raise DimensionError(f"multipliers: expected one sequence per agent ({ocp.n_agents})")
    extra = [tuple(multipliers[i]) if multipliers else () for i in range(ocp.n_agents)]
    states, _ = ocp.record_samples(record, s.interval + 1)
    seen = estimate_noise(states, record.episodes())
    source = "estimated" if s.state_noise is None else "given"
    sigma = seen if s.state_noise is None else np.full(states.shape[1], float(s.state_noise))
    report: dict[str, Any] = {"source": source, "sigma": sigma.tolist(), "seen": seen.tolist()}
    if not (noisy_columns(sigma, states) if source == "estimated" else sigma.any()):
        result = _iterate(record, ocp, bases, initial, s, extra, None)
        return replace(result, noise={**report, "noisy": False})
    uniform_step(record)
    tried = s.noise_intervals if s.samples_per_interval is None else (s.interval,)
    runs = []
    for per in tried:
        smoother = Smoother(2 * per + 1)
        if not smoother.fits(record, 4 * per):
            continue
        plan = NoisePlan(
            sigma**2, smoother.variance_factor, smoother.autocorrelation, per, per // 4 or 1
        )
        runs.append(_iterate(smoother.apply(record), ocp, bases, initial, s, extra, plan))
        if on_interval is not None:
            on_interval(per, runs[-1].error_estimate)
    if not runs:
        shortest = min(p.stop - p.start for p in record.episodes())
        raise SpecError(
            record.source,
            "episode",
            f"learning from a noisy record smooths it over 2 intervals + 1 samples and needs 4 "
            f"intervals per episode after that: the shortest episode has {shortest} samples, "
            f"the interval {min(tried)} needs {6 * min(tried) + 1}",
        )
    best = min(runs, key=lambda r: r.error_estimate)
    candidates = [
        {"interval": r.interval, "status": r.status, "error_estimate": r.error_estimate}
        for r in runs
    ]
    noise = {**report, "noisy": True, "window": 2 * best.interval + 1, "candidates": candidates}
    return replace(best, noise=noise)


def noise_disagreement(noise: Mapping[str, Any]) -> str:
    """A sentence when a given noise level and the one the record shows differ by more than
    3x in some state (the corrections assume the given one), else empty."""
    if noise.get("source") != "given" or not noise.get("seen"):
        return ""
    given, seen = np.asarray(noise["sigma"]), np.asarray(noise["seen"])
    ratio = np.maximum(given, 1e-300) / np.maximum(seen, 1e-300)
    k = int(np.argmax(np.abs(np.log(ratio))))
    if 1 / 3 <= ratio[k] <= 3:
        return ""
    return (
        f"the given --state-noise {given[k]:.3g} is {ratio[k]:.2g} times what the record shows "
        f"in state {k} ({seen[k]:.3g}): the corrections assume the given one"
    )


def _iterate(
    record: Record,
    ocp: OptimalControlProblem,
    bases: Sequence[Basis],
    initial: Sequence[Policy],
    s: OffPolicySettings,
    extra: list[tuple[sympy.Expr, ...]],
    plan: NoisePlan | None,
) -> OffPolicyResult:
    """The iteration on one (smoothed) record: evaluate every agent on the same intervals,
    diagnose, improve all at once, stop; ``plan`` None for a noise-free record."""
    # Long on purpose: the iteration reads as the algorithm.
    per = s.interval if plan is None else plan.interval
    states, inputs = ocp.record_samples(record, per + 1)
    edges = interval_edges(record, per)
    if edges[0].size == 0:
        raise DimensionError("record: no interval of samples_per_interval samples")
    pieces = [
        RecordRegression(i, ocp, bases[i], record, states, edges, s, extra[i])
        for i in range(ocp.n_agents)
    ]
    policies = list(initial)
    theta = [np.zeros(b.size) for b in bases]
    weights = [np.zeros((ocp.input_sizes[0], p.features.shape[1])) for p in pieces]
    history: list[dict[str, Any]] = []
    done = {"status": "max_iterations", "message": ""}
    for iteration in range(1, s.max_iterations + 1):
        mu = None if plan else np.stack([np.asarray(p(states)) for p in policies], axis=1)
        diagnostics, new_theta = [], []
        for i, piece in enumerate(pieces):
            if plan is None:
                solved, diag = piece.evaluate(mu, inputs, s)  # type: ignore[arg-type]
            else:
                solved, diag = piece.evaluate_noisy(policies, inputs, s, plan)
            diagnostics.append(diag)
            if solved is None:
                history.append({"iteration": iteration, "change": None, "agents": diagnostics})
                done = {"status": "excitation_lost", "message": _lost(iteration, i, diag)}
                break
            new_theta.append(solved[0])
            weights[i] = solved[1]
        if done["status"] == "excitation_lost":
            break
        change = max(float(np.sum((a - b) ** 2)) for a, b in zip(new_theta, theta, strict=True))
        theta = new_theta
        history.append(
            {
                "iteration": iteration,
                "change": change,
                "theta": [t.tolist() for t in theta],
                "agents": diagnostics,
            }
        )
        policies = [piece.policy(weights[i]) for i, piece in enumerate(pieces)]
        if iteration > 1 and change <= s.epsilon:
            done["status"] = "stopped"
            break
    else:
        done["message"] = f"no convergence in {s.max_iterations} iterations (change {change:.3g})"
    estimates = [float("inf")] * len(pieces)
    if done["status"] != "excitation_lost":  # the last equations of every agent were solved
        estimates = [p.error_estimate() for p in pieces]
        for diag, estimate in zip(history[-1]["agents"], estimates, strict=True):
            diag["error_estimate"] = estimate
    if done["status"] == "stopped":
        done = _stopped(iteration, change, diagnostics, estimates, s, plan is None)
    return OffPolicyResult(
        done["status"],
        done["status"] == "converged",
        done["message"],
        tuple(theta),
        tuple(weights),
        tuple(p.symbolic for p in pieces),
        tuple(history),
        len(history),
        tuple(bases),
        error_estimate=max(estimates),
        interval=per,
    )


def _lost(iteration: int, i: int, diag: dict[str, Any]) -> str:
    """The message of lost excitation (or of noise that covers it)."""
    if diag.get("noise_covers_excitation"):
        return (
            f"excitation lost at iteration {iteration}, agent {i}: the noise covers a direction "
            "of the excitation (the corrected normal matrix is not positive definite); record "
            "longer or probe harder"
        )
    return (
        f"excitation lost at iteration {iteration}, agent {i}: rank {diag['rank']} "
        f"of {diag['unknowns']} unknowns (condition {diag['condition']:.3g}, "
        f"{100 * diag['informative_share']:.0f}% of the intervals informative)"
    )


def _stopped(
    iteration: int,
    change: float,
    diagnostics: list[dict[str, Any]],
    estimates: list[float],
    s: OffPolicySettings,
    exact: bool,
) -> dict[str, str]:
    """The status once the weights stopped: converged only if every value is known to the
    tolerance (its ``estimates``; and, on an exact record, its equations are solved to it)."""
    k = int(np.argmax(estimates))
    tol = s.evaluation_tolerance
    if estimates[k] > tol:
        return {
            "status": "evaluation_inaccurate",
            "message": (
                f"the weights stopped at iteration {iteration}, but agent {k}'s value has an "
                f"estimated relative error of {estimates[k]:.3g} > {tol:g} (jackknife over "
                f"{BLOCKS} blocks of intervals): record longer, probe harder, or give a "
                "larger --tolerance"
            ),
        }
    worst = max(d["residual"] for d in diagnostics)
    if exact and worst > tol:
        return {
            "status": "evaluation_inaccurate",
            "message": (
                f"the weights stopped at iteration {iteration}, but the evaluation residual "
                f"is {worst:.3g} > {tol:g}: the basis or the integrals cannot represent V_i"
            ),
        }
    return {
        "status": "converged",
        "message": (
            f"converged in {iteration} iterations (change {change:.3g}, estimated relative "
            f"error {max(estimates):.2g})"
        ),
    }


def interval_edges(record: Record, per: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Start and end sample indices of the record's intervals of ``per`` steps, each within
    one episode (a trailing part shorter than ``per`` is not used)."""
    starts, ends = [], []
    for part in record.episodes():
        first = np.arange(part.start, part.stop - per, per)
        starts.append(first)
        ends.append(first + per)
    return np.concatenate(starts).astype(np.intp), np.concatenate(ends).astype(np.intp)


def numeric_policy(policy: ca.Function) -> Policy:
    """A CasADi policy of X as a function of stacked states (T, size) -> (T, m)."""

    def call(states: FloatArray) -> FloatArray:
        out = policy.map(states.shape[0])(states.T)
        return np.asarray(out, dtype=np.float64).T.reshape(states.shape[0], -1)

    return call
