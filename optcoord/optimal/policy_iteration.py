"""Multiagent policy iteration (report (29)-(30), Algorithm 1; approximate-PI paper).

Every agent i approximates ``V_i = Phi_i^T theta_i`` and, at iteration l:

1. **policy evaluation** with the joint policy ``u_l``: theta_{i,l} by least squares over
   samples of either
   * ``model``: the policy-evaluation equation (29) at sample states (a model-based residual),
   * ``data`` (Algorithm 1): the integral Bellman equation (33)/(37) over intervals of length
     T along closed-loop trajectories - ``z_i(t_k) = Psi_i(t_k)^T theta_i``, solved by batch
     least squares (38) or by the normalised Kaczmarz rule (31); the integrals exact (CVODES)
     or by the trapezoid rule on samples;
2. **policy improvement** (30)/(39): ``u_{i,l+1} = -1/2 R_i^{-1} g_i^T dPhi_i/dx_i theta_{i,l}``
   (all agents at once);

until ``max_i ||theta_{i,l+1} - theta_{i,l}||^2 <= eps``.

Before iterating, the initial joint policy is checked: its closed loop, linearised at the
equilibrium (all agents at the leader, or at the origin), must be Hurwitz - in disagreement
coordinates when there is no leader and the agents are identical (consensus is then a
subspace of equilibria).  Statuses (:data:`PI_STATUSES`): ``converged``, ``max_iterations``,
``not_admissible`` (with the reason), ``excitation_lost`` (naming the agent and iteration).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from optcoord.errors import DimensionError
from optcoord.optimal.bases import Basis
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.residuals import Residuals

__all__ = [
    "METHODS",
    "PI_STATUSES",
    "IterationRecord",
    "PIResult",
    "PISettings",
    "policy_iteration",
]

FloatArray = NDArray[np.float64]

CONVERGED, MAX_ITERATIONS, NOT_ADMISSIBLE, EXCITATION_LOST = (
    "converged",
    "max_iterations",
    "not_admissible",
    "excitation_lost",
)
PI_STATUSES = (CONVERGED, MAX_ITERATIONS, NOT_ADMISSIBLE, EXCITATION_LOST)
METHODS = ("model", "data")
UPDATES = ("least_squares", "kaczmarz")
INTEGRALS = ("exact", "trapezoid")


@dataclass(frozen=True)
class PISettings:
    """Settings of :func:`policy_iteration`.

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
    seed: int = 0

    def __post_init__(self) -> None:
        for name, value, allowed in (
            ("method", self.method, METHODS),
            ("update", self.update, UPDATES),
            ("integral", self.integral, INTEGRALS),
        ):
            if value not in allowed:
                raise ValueError(f"{name}: unknown {value!r}; known: {', '.join(allowed)}")
        if self.samples < 1 or self.intervals < 1 or self.steps < 1 or self.max_iterations < 1:
            raise ValueError("samples, intervals, steps and max_iterations must be >= 1")
        if not (self.period > 0 and self.box > 0 and self.epsilon > 0):
            raise ValueError("period, box and epsilon must be > 0")


@dataclass(frozen=True)
class IterationRecord:
    """Diagnostics of one iteration, per agent."""

    theta: tuple[FloatArray, ...]
    rank: tuple[int, ...]
    condition: tuple[float, ...]
    residual_norm: tuple[float, ...]
    probe_values: tuple[FloatArray, ...]
    change: float


@dataclass(frozen=True)
class PIResult:
    """The outcome of policy iteration."""

    status: str
    success: bool
    message: str
    theta: tuple[FloatArray, ...]
    iterations: int
    history: tuple[IterationRecord, ...]
    bases: tuple[Basis, ...]
    agent: int | None = None
    monotone: bool | None = None


def _equilibrium(ocp: NetworkOCP) -> FloatArray:
    return np.tile(ocp.leader if ocp.pinning.any() else np.zeros(ocp.n_states), ocp.n_agents)


def admissibility(
    ocp: NetworkOCP, residuals: Residuals, policies: Sequence[ca.Function]
) -> tuple[bool, str]:
    """Is the closed loop of ``policies`` locally asymptotically stable (to consensus)?"""
    x = residuals.x
    closed = ca.Function("cl", [x], [ca.jacobian(ocp.dynamics(x, [p(x) for p in policies]), x)])
    a = np.asarray(closed(_equilibrium(ocp)), dtype=np.float64)
    identical = all(ag.f == ocp.agents[0].f and ag.g == ocp.agents[0].g for ag in ocp.agents)
    if not ocp.pinning.any() and identical and ocp.n_agents > 1:
        w = sla.null_space(np.ones((1, ocp.n_agents)))
        t = np.kron(w, np.eye(ocp.n_states))
        a = t.T @ a @ t
        where = "in disagreement coordinates"
    else:
        where = "at the equilibrium"
    eig = np.linalg.eigvals(a) if a.size else np.zeros(0)
    worst = float(eig.real.max(initial=-np.inf))
    if worst >= 0:
        return False, (
            f"the initial policy does not stabilise the network: its closed loop, "
            f"linearised {where}, has an eigenvalue with real part {worst:.4g} >= 0"
        )
    return True, f"linearised closed loop Hurwitz {where} (spectral abscissa {worst:.4g})"


def policy_iteration(
    ocp: NetworkOCP,
    bases: Sequence[Basis],
    initial: Sequence[ca.Function] | Sequence[Callable[[ca.SX], ca.SX]],
    *,
    settings: PISettings | None = None,
    probe: FloatArray | None = None,
    progress: Callable[[int, float], None] | None = None,
) -> PIResult:
    """Run multiagent policy iteration from the initial joint policy.

    Parameters
    ----------
    ocp : NetworkOCP
    bases : one Basis per agent
    initial : one policy per agent, CasADi Functions (or callables) ``X -> u_i``
    settings : PISettings
    probe : (P, N n) ndarray, optional
        States at which V_{i,l} is recorded every iteration (Theorem 3 monotonicity).
    progress : callable, optional
        Called with (iteration, change) after each iteration.
    """
    # Long on purpose: Algorithm 1's loop with a status decided at each step (admissibility,
    # excitation, convergence); the steps are functions, the loop keeps the bookkeeping.
    s = settings or PISettings()
    res = Residuals(ocp, bases)
    x = res.x
    policies = [
        p if isinstance(p, ca.Function) else ca.Function(f"u{i}", [x], [p(x)])
        for i, p in enumerate(initial)
    ]
    if len(policies) != ocp.n_agents:
        raise DimensionError(f"initial: expected {ocp.n_agents} policies, got {len(policies)}")
    ok, reason = admissibility(ocp, res, policies)
    if not ok:
        return PIResult(NOT_ADMISSIBLE, False, reason, (), 0, (), tuple(bases))
    rng = np.random.default_rng(s.seed)
    dim = ocp.n_agents * ocp.n_states
    centre = _equilibrium(ocp)
    probe_states = (
        centre + rng.uniform(-s.box, s.box, (5, dim))
        if probe is None
        else np.asarray(probe, dtype=np.float64)
    )
    theta = [np.zeros(b.size) for b in bases]
    history: list[IterationRecord] = []
    minimizers = [res.minimizer(i) for i in range(ocp.n_agents)]
    values = [res.value(i) for i in range(ocp.n_agents)]
    # one batch of sample states for all iterations (as least-squares policy iteration does):
    # the iteration is then a fixed map, which converges even when V is not representable
    states = centre + rng.uniform(-s.box, s.box, (s.samples, dim))
    for it in range(1, s.max_iterations + 1):
        new, ranks, conds, norms = [], [], [], []
        for i in range(ocp.n_agents):
            rows, targets = _regression(res, i, policies, states, s, rng)
            solved = _solve(rows, targets, s, theta[i])
            if solved is None:
                return PIResult(
                    EXCITATION_LOST,
                    False,
                    f"excitation lost: agent {i}, iteration {it}: the regressors "
                    f"have rank {np.linalg.matrix_rank(rows)} < {bases[i].size} "
                    "basis functions",
                    tuple(theta),
                    it - 1,
                    tuple(history),
                    tuple(bases),
                    agent=i,
                )
            th, rank, cond, norm = solved
            new.append(th)
            ranks.append(rank)
            conds.append(cond)
            norms.append(norm)
        change = max(float(np.sum((a - b) ** 2)) for a, b in zip(new, theta, strict=True))
        theta = new
        probes = tuple(
            np.asarray([float(values[i](p, theta[i])) for p in probe_states])
            for i in range(ocp.n_agents)
        )
        history.append(
            IterationRecord(tuple(theta), tuple(ranks), tuple(conds), tuple(norms), probes, change)
        )
        if progress is not None:
            progress(it, change)
        policies = [
            ca.Function(f"u{i}", [x], [minimizers[i](x, ca.DM(theta[i]))])
            for i in range(ocp.n_agents)
        ]
        if it > 1 and change <= s.epsilon:
            return PIResult(
                CONVERGED,
                True,
                f"converged in {it} iterations (change {change:.3g})",
                tuple(theta),
                it,
                tuple(history),
                tuple(bases),
                monotone=_monotone(history),
            )
    return PIResult(
        MAX_ITERATIONS,
        False,
        f"no convergence in {s.max_iterations} iterations (last change {history[-1].change:.3g})",
        tuple(theta),
        s.max_iterations,
        tuple(history),
        tuple(bases),
        monotone=_monotone(history),
    )


def _monotone(history: Sequence[IterationRecord]) -> bool:
    """Theorem 3 (31), recorded: V_{i,l+1} <= V_{i,l} on the probe set (relative 1e-9)."""
    for a, b in itertools.pairwise(history):
        for va, vb in zip(a.probe_values, b.probe_values, strict=True):
            if np.any(vb > va + 1e-9 * (1 + np.abs(va))):
                return False
    return True


def _regression(
    res: Residuals,
    i: int,
    policies: Sequence[ca.Function],
    states: FloatArray,
    s: PISettings,
    rng: np.random.Generator,
) -> tuple[FloatArray, FloatArray]:
    """Rows and targets of agent i's least-squares problem (one row per sample)."""
    if s.method == "model":
        rows, targets = res.evaluation_regression(i, policies).map(states.shape[0])(states.T)
        return np.asarray(rows).T, np.asarray(targets).ravel()
    starts = states
    count = starts.shape[0]
    phases = np.random.default_rng(s.seed + 1).uniform(0, 2 * np.pi, (4 * res.ocp.n_agents, count))
    psi_all, z_all = [], []
    if s.integral == "exact":
        step = res.integral_regression(i, policies, s.period, probing=s.probing).map(count)
        current: Any = starts.T
        for _ in range(s.intervals):
            psi, z, end = step(current, phases)
            psi_all.append(np.asarray(psi).T)
            z_all.append(np.asarray(z).ravel())
            current = end
    else:
        if s.probing > 0:
            raise ValueError("probing: combine probing noise with integral='exact'")
        flow = res.integral_regression(i, policies, s.period / s.steps).map(count)
        feats = res.features(i).map(starts.shape[0])
        cost = _cost_function(res, i, policies).map(starts.shape[0])
        current = starts.T
        samples: list[Any]
        for _ in range(s.intervals):
            samples = [current]
            for _ in range(s.steps):
                samples.append(flow(current, phases)[2])
                current = samples[-1]
            r = np.stack([np.asarray(cost(c)).ravel() for c in samples])  # (steps+1, S)
            h = s.period / s.steps
            z_all.append(h * (0.5 * r[0] + r[1:-1].sum(axis=0) + 0.5 * r[-1]))
            psi_all.append((np.asarray(feats(samples[0])) - np.asarray(feats(samples[-1]))).T)
    return np.vstack(psi_all), np.concatenate(z_all)


def _cost_function(res: Residuals, i: int, policies: Sequence[ca.Function]) -> ca.Function:
    x = res.x
    return ca.Function("r", [x], [res.ocp.running_cost(i, x, policies[i](x))])


def _solve(
    rows: FloatArray, targets: FloatArray, s: PISettings, previous: FloatArray
) -> tuple[FloatArray, int, float, float] | None:
    """theta by batch least squares (38) or a Kaczmarz sweep (31); None when rank deficient."""
    sv = np.linalg.svd(rows, compute_uv=False)  # Xi's singular values; Xi^T Xi has their squares
    rank = int(np.sum(sv > s.rank_tolerance * sv.max())) if sv.size and sv.max() > 0 else 0
    if rank < rows.shape[1]:
        return None
    cond = float((sv.max() / sv.min()) ** 2)  # condition number of Xi^T Xi
    if s.update == "least_squares":
        theta = np.asarray(np.linalg.lstsq(rows, targets, rcond=None)[0], dtype=np.float64)
    else:  # normalised Kaczmarz (31): theta += psi (z - psi^T theta) / (1 + psi^T psi), sweeps
        theta = previous.copy()
        for _ in range(200):
            for psi, z in zip(rows, targets, strict=True):
                theta += psi * (z - psi @ theta) / (1.0 + psi @ psi)
    norm = float(np.linalg.norm(rows @ theta - targets))
    return theta, rank, cond, norm


def default_policies(
    ocp: NetworkOCP, residuals: Residuals | None = None
) -> tuple[list[ca.Function] | None, str]:
    """An admissible initial joint policy when the problem gives none, or the reason why not.

    Tries the neighbourhood consensus feedback ``u_i = -c g_i(x_i)^T (sum_{j in N_i}
    (x_i - x_j) + b_i0 (x_i - x_0))`` for c = 0.5, 1, 2, 4, 8, 16 and returns the first whose
    linearised closed loop is Hurwitz (see :func:`admissibility`).
    """
    x = ca.SX.sym("X", ocp.n_agents * ocp.n_states) if residuals is None else residuals.x
    res = residuals
    reason = "no candidate tried"
    for c in (0.5, 1.0, 2.0, 4.0, 8.0, 16.0):
        policies = []
        for i, agent in enumerate(ocp.agents):
            xi = ocp.agent_state(x, i)
            error: Any = ca.DM.zeros(ocp.n_states)
            for j in ocp.neighbours(i):
                error = error + xi - ocp.agent_state(x, j)
            if ocp.pinning[i] > 0:
                error = error + ocp.pinning[i] * (xi - ca.DM(ocp.leader))
            _, g = agent.casadi_functions()
            policies.append(ca.Function(f"u{i}", [x], [-c * g(xi).T @ error]))
        if res is None:
            from optcoord.optimal.bases import make_basis

            res = Residuals(
                ocp,
                [
                    make_basis(
                        "report", i, ocp.neighbours(i), ocp.n_states, pinned=float(ocp.pinning[i])
                    )
                    for i in range(ocp.n_agents)
                ],
            )
        ok, reason = admissibility(ocp, res, policies)
        if ok:
            return policies, f"consensus feedback with gain {c:g}: {reason}"
    return None, f"no admissible consensus feedback found (last: {reason}); give `policy`"
