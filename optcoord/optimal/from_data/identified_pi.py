"""Policy iteration on agents identified from a record (``--algorithm output-error``).

Every agent's linear model is identified from the record by output-error maximum likelihood
(:func:`~optcoord.optimal.from_data.output_error.identify_linear`) - one model from all their
samples when the agents are known to be identical (``identical``: the problem file gives them
one model), which also keeps the consensus subspace of a leaderless network invariant, as it is
for the true agents, rather than broken by each fit's own error; model-based policy
iteration (Algorithm 1, :func:`~optcoord.optimal.model_based.policy_iteration.policy_iteration`)
then runs on the network with those agents and the problem's costs, bases and initial policy.

**Its error.** The identified models carry a covariance, and the learned weights inherit it:
along each principal direction ``v_k`` of a fit's covariance (standard deviation ``s_k``) the
model is moved by ``s_k v_k`` and policy iteration is run again from the same start; the changes
of the weights, summed in squares over the directions, are their covariance to first order.  The
fit's discretisation bound (``LinearFit.discretisation``: the change of the model when the
inputs are interpolated by cubics, not quintics) is one more such move, its change added in
squares as if it were a standard deviation.  ``error_estimate`` is ``3 max sd / max |theta|``
over the agents (as the off-policy learner's), and ``converged`` needs it within the tolerance:
a record too short or too noisy for the asked accuracy is ``evaluation_inaccurate`` with the
estimate in its message.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import ClassVar

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from optcoord.model.agents import AgentModel
from optcoord.model.records import Record
from optcoord.optimal.bases import Basis
from optcoord.optimal.from_data.output_error import LinearFit, identify_linear
from optcoord.optimal.model_based.pi_settings import PISettings
from optcoord.optimal.model_based.policy_iteration import PI_STATUSES, PIResult, policy_iteration
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.results import Result

__all__ = ["IDENTIFIED_STATUSES", "IdentifiedResult", "identified_policy_iteration"]

FloatArray = NDArray[np.float64]

IDENTIFIED_STATUSES = tuple(dict.fromkeys((*PI_STATUSES, "identification_failed")))
"""Statuses of :class:`IdentifiedResult`: policy iteration's, and ``identification_failed``
(an agent's model could not be identified: its fit's status and message)."""


MOVING_LEADER = (
    "; the identified agents' drift differs from the moving leader's by their identification "
    "error, and tracking it needs them equal: output-error does not impose that, so learn "
    "this network with --algorithm off-policy"
)
"""Appended when a moving leader makes the identified network's initial policy not admissible."""


@dataclass(frozen=True)
class IdentifiedResult(Result):
    """Policy iteration on identified agents.

    Attributes
    ----------
    pi : PIResult or None
        Policy iteration on the identified network (None when identification failed).
    fits : tuple of LinearFit
        Per agent, its identified model (the same fit for agents identified together).
    error_estimate : float
        ``3 max sd / max |theta|`` over the agents (module docstring); inf when not estimated.
    theta_sd : tuple of ndarray
        Per agent, the standard deviation of each weight.
    """

    STATUSES: ClassVar[tuple[str, ...]] = IDENTIFIED_STATUSES
    SUCCESSES: ClassVar[frozenset[str] | None] = frozenset({"converged"})

    pi: PIResult | None
    fits: tuple[LinearFit, ...]
    error_estimate: float = float("inf")
    theta_sd: tuple[FloatArray, ...] = ()

    @property
    def theta(self) -> tuple[FloatArray, ...]:
        """The learned weights per agent (empty when identification failed)."""
        return self.pi.theta if self.pi is not None else ()

    @property
    def bases(self) -> tuple[Basis, ...]:
        """The value bases per agent (empty when identification failed)."""
        return self.pi.bases if self.pi is not None else ()


def identified_policy_iteration(
    record: Record,
    ocp: NetworkOCP,
    bases: Sequence[Basis],
    initial: Sequence[ca.Function],
    *,
    tolerance: float = 1e-3,
    settings: PISettings | None = None,
    identical: bool = False,
    on_fit: Callable[[int, int], None] | None = None,
) -> IdentifiedResult:
    """Identify every agent of ``record``, then run policy iteration on the identified network
    and estimate its error (module docstring).

    Parameters
    ----------
    record : Record
        Uniformly sampled states and inputs of every agent of ``ocp``.
    ocp : NetworkOCP
        The network, costs and leader; its agents give only the sizes.
    bases, initial
        One value basis and one admissible initial policy per agent.
    tolerance : float
        The largest ``error_estimate`` of a ``converged`` result.
    settings : PISettings, optional
        Of the model-based policy iteration (default: the ``model`` method).
    identical : bool
        Identify one model from every agent's samples.
    on_fit : callable, optional
        ``on_fit(done, total)`` after each identification and each run of the propagation.
    """
    everyone = tuple(range(ocp.n_agents))
    groups = [everyone] if identical else [(i,) for i in everyone]
    found: list[LinearFit] = []
    for done, group in enumerate(groups, start=1):
        found.append(identify_linear(record, group))
        if on_fit is not None:
            on_fit(done, len(groups))
    fits = [next(f for f in found if i in f.agents) for i in everyone]
    failed = next((f for f in found if not f.success), None)
    if failed is not None:
        message = f"identification {failed.status}: {failed.message}"
        return IdentifiedResult("identification_failed", False, message, None, tuple(fits))
    s = settings or PISettings(method="model")
    pi = policy_iteration(_identified(ocp, fits), list(bases), initial, settings=s)
    if pi.status != "converged":
        hint = MOVING_LEADER if pi.status == "not_admissible" and ocp.moving else ""
        return IdentifiedResult(pi.status, False, pi.message + hint, pi, tuple(fits))
    sd = _propagated(ocp, fits, bases, initial, s, pi, on_fit)
    estimate = 3 * max(
        float(d.max() / max(np.abs(t).max(), np.finfo(float).tiny))
        for d, t in zip(sd, pi.theta, strict=True)
    )
    if not np.isfinite(estimate):
        message = (
            "policy iteration did not converge on a model moved within the identified models' "
            "uncertainty, so the error of the weights is not bounded: a longer record, or less "
            "noise, is needed"
        )
        return IdentifiedResult("evaluation_inaccurate", False, message, pi, tuple(fits))
    if estimate > tolerance:
        message = (
            f"the identified models' uncertainty gives the weights an estimated relative error "
            f"of {estimate:.2g}, above the tolerance {tolerance:g}: a longer record, or less "
            "noise, is needed for that accuracy"
        )
        return IdentifiedResult(
            "evaluation_inaccurate", False, message, pi, tuple(fits), estimate, tuple(sd)
        )
    message = f"{pi.message}; estimated relative error {estimate:.2g}"
    return IdentifiedResult("converged", True, message, pi, tuple(fits), estimate, tuple(sd))


def _identified(ocp: NetworkOCP, fits: Sequence[LinearFit]) -> NetworkOCP:
    agents = tuple(AgentModel.linear(f.a, f.b, name="identified") for f in fits)
    return replace(ocp, agents=agents)


def _propagated(
    ocp: NetworkOCP,
    fits: Sequence[LinearFit],
    bases: Sequence[Basis],
    initial: Sequence[ca.Function],
    settings: PISettings,
    nominal: PIResult,
    on_fit: Callable[[int, int], None] | None,
) -> list[FloatArray]:
    """Each agent's weight standard deviations: policy iteration rerun along the principal
    directions of every fit's covariance and along its discretisation's change (module
    docstring)."""
    distinct = list({id(f): f for f in fits}.values())
    moves = [
        (f, move)
        for f in distinct
        for move in [*_principal_moves(f.covariance), f.discretisation]
        if move.size and np.abs(move).max() > 0
    ]
    variance = [np.zeros_like(t) for t in nominal.theta]
    for done, (fit, move) in enumerate(moves, start=1):
        shifted = fit.theta + move
        a, b = shifted[: fit.a.size].reshape(fit.a.shape), shifted[fit.a.size :]
        changed = replace(fit, a=a, b=b.reshape(fit.b.shape))
        moved = [changed if f is fit else f for f in fits]
        rerun = policy_iteration(_identified(ocp, moved), list(bases), initial, settings=settings)
        if rerun.status != "converged":
            return [np.full_like(t, np.inf) for t in nominal.theta]
        for k, theta in enumerate(rerun.theta):
            variance[k] += (theta - nominal.theta[k]) ** 2
        if on_fit is not None:
            on_fit(len(distinct) + done, len(distinct) + len(moves))
    return [np.sqrt(v) for v in variance]


def _principal_moves(covariance: FloatArray) -> list[FloatArray]:
    """``s_k v_k`` for the eigenpairs of ``covariance`` (those above 1e-30 of the largest)."""
    values, vectors = np.linalg.eigh((covariance + covariance.T) / 2)
    keep = values > 1e-30 * max(values.max(), 0.0)
    return [np.sqrt(v) * vectors[:, k] for k, v in enumerate(values) if keep[k]]
