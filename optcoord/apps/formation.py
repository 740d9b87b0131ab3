"""Formation control of unicycles by the linearised sign law (report Sec. 6.1.1-6.1.3).

* The moving frame (report 6.1.1) of the desired trajectory q_0(t): ``e_1 = q_0'/|q_0'|``,
  ``e_2 = (-e_12, e_11)``; formation offsets (54) ``P_i(t) = a_i1 e_1(t) + a_i2 e_2(t)``.
* The off-centre point (56) ``z_i = (x_i + R cos th_i, y_i + R sin th_i)`` with ``z_i' = u_i``
  and its inverse ``[v, w] = [[cos, sin], [-sin/R, cos/R]] u``.
* The sign law (57)-(58): ``u_i = sum_j alpha_ij sgn(z_j - z_i + P_i - P_j) + q_0' + P_i'``
  componentwise.  In the error coordinates ``w_i = z_i - q_0 - P_i`` this is exactly the
  vector sign consensus ``w_i' = sum_j alpha_ij sgn(w_j - w_i)`` of report (12), so the
  formation is simulated by the exact event-driven simulator with the Theorem 1 gains of
  :mod:`optcoord.consensus.gains` (the same alpha in both coordinates, report's guideline 1-4).
  The shape is reached up to a common translation (no robot in (57)-(58) measures q_0 itself).
* Shape changes (rectangle -> line -> rhombus -> point, Figure 26) are segments with new
  offsets; w jumps with P at a change, z is continuous.

The unicycle headings follow from z' = u through the continuous linearising loop
``th' = (-sin th u_1 + cos th u_2) / R`` (integrated by DOP853 between the events).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from optcoord.consensus.gains import GainSettings, GainSynthesizer
from optcoord.consensus.simulation import simulate_event_driven
from optcoord.consensus.trajectory import Trajectory
from optcoord.errors import DimensionError
from optcoord.model.network import SwitchingSequence
from optcoord.results import Result

__all__ = [
    "CHAINED_STATUSES",
    "OBSERVER_GAINS",
    "ChainedFormationRun",
    "FormationRun",
    "MovingFrame",
    "chained_formation",
    "chained_inputs",
    "from_chained",
    "observer_gains",
    "sign_formation",
    "to_chained",
    "unicycle_from_chained_inputs",
    "unicycle_inputs",
]

CHAINED_STATUSES = ("completed", "singular")
"""Statuses of :func:`chained_formation` (:func:`sign_formation` reports the
simulator's ``SIM_STATUSES``)."""

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MovingFrame:
    """q_0(t) and its derivative (callables t -> (2,)); the frame needs q_0'(t) != 0, unless
    ``rest_heading`` gives the direction of e_1 (radians) wherever q_0 is at rest."""

    q0: Callable[[float], ArrayLike]
    q0_dot: Callable[[float], ArrayLike]
    rest_heading: float | None = None

    @classmethod
    def straight(cls, start: ArrayLike, velocity: ArrayLike, heading: float) -> MovingFrame:
        """q_0(t) = start + velocity t; at rest (velocity 0) the frame points at ``heading``."""
        p0 = np.asarray(start, dtype=np.float64)
        v = np.asarray(velocity, dtype=np.float64)
        return cls(q0=lambda t: p0 + v * t, q0_dot=lambda t: v, rest_heading=heading)

    def axes(self, t: float) -> tuple[FloatArray, FloatArray]:
        """(e_1(t), e_2(t))."""
        d = np.asarray(self.q0_dot(t), dtype=np.float64)
        speed = float(np.linalg.norm(d))
        if speed == 0 and self.rest_heading is not None:
            d, speed = np.array([np.cos(self.rest_heading), np.sin(self.rest_heading)]), 1.0
        if speed == 0:
            raise DimensionError(f"moving frame: q_0'({t:g}) = 0 has no direction")
        e1 = d / speed
        return e1, np.array([-e1[1], e1[0]])

    def offsets(self, t: float, alpha: FloatArray) -> FloatArray:
        """(54): P_i(t) = a_i1 e_1(t) + a_i2 e_2(t), (N, 2)."""
        e1, e2 = self.axes(t)
        return np.asarray(alpha[:, :1] * e1 + alpha[:, 1:] * e2)


def unicycle_inputs(theta: ArrayLike, u: ArrayLike, radius: float) -> FloatArray:
    """The inverse of (56): (v, w) from the off-centre velocity u (N, 2)."""
    th, uu = np.asarray(theta, dtype=np.float64), np.asarray(u, dtype=np.float64)
    c, s = np.cos(th), np.sin(th)
    return np.column_stack([c * uu[:, 0] + s * uu[:, 1], (-s * uu[:, 0] + c * uu[:, 1]) / radius])


@dataclass(frozen=True)
class FormationRun(Result):
    """Samples of a formation run."""

    t: FloatArray
    w: FloatArray  # (T, N, 2) error coordinates
    z: FloatArray  # (T, N, 2) off-centre points
    desired: FloatArray  # (T, N, 2) q_0 + P_i
    theta: FloatArray  # (T, N) headings
    segments: tuple[float, ...]
    trajectories: tuple[Trajectory, ...] = ()  # each segment's sign consensus in w

    @property
    def formation_error(self) -> FloatArray:
        """(T,): the largest deviation from the shape, ``max_i |w_i - mean_j w_j|`` (the shape is
        reached up to a common translation)."""
        centred = self.w - self.w.mean(axis=1, keepdims=True)
        return np.asarray(np.linalg.norm(centred, axis=2).max(axis=1))


def sign_formation(
    sequence: SwitchingSequence,
    frame: MovingFrame,
    schedule: Sequence[tuple[float, ArrayLike]],
    z0: ArrayLike,
    theta0: ArrayLike,
    *,
    horizon: float,
    radius: float = 0.1,
    settings: GainSettings | None = None,
    samples: int = 50,
    progress: Callable[[float], None] | None = None,
) -> FormationRun:
    """Run the sign formation law over ``[0, horizon]``.

    Parameters
    ----------
    schedule : [(t_start, alpha (N, 2)), ...]
        The formation offsets a_il in force from each t_start (the first at 0).
    z0, theta0 : (N, 2), (N,)
        Initial off-centre points and headings.
    samples : int
        Samples per segment of the pose reconstruction.
    progress : callable, optional
        Called with the time reached, as the simulation moves on.
    """
    z = np.asarray(z0, dtype=np.float64)
    th = np.asarray(theta0, dtype=np.float64)
    n = sequence.n_agents
    if z.shape != (n, 2) or th.shape != (n,):
        raise DimensionError(f"z0/theta0: expected ({n}, 2) and ({n},)")
    starts = [float(s) for s, _ in schedule]
    if not starts or starts[0] != 0.0 or any(b <= a for a, b in itertools.pairwise(starts)):
        raise DimensionError("schedule: increasing start times from 0")
    ends = [*starts[1:], float(horizon)]
    ts, ws, zs, ds, ths = [], [], [], [], []
    runs: list[Trajectory] = []
    status, message = "completed", f"simulated to t = {horizon:g} s"
    synth = GainSynthesizer(sequence, settings=settings)
    for (start, alpha), end in zip(schedule, ends, strict=True):
        a = np.asarray(alpha, dtype=np.float64)
        if a.shape != (n, 2):
            raise DimensionError(f"schedule: offsets must be ({n}, 2)")
        w0 = z - np.asarray(frame.q0(start), dtype=np.float64) - frame.offsets(start, a)
        local = SwitchingSequence(
            list(sequence.matrices), sequence.dwell, periodic=sequence.periodic, t0=0.0
        )
        moved = None if progress is None else (lambda t, s=start: progress(s + t))
        traj = simulate_event_driven(local, w0, synth, horizon=end - start, progress=moved)
        runs.append(traj)
        if not traj.success:
            status, message = traj.status, traj.message
        grid = np.unique(np.concatenate([traj.t, np.linspace(0, end - start, samples)]))
        w = traj.at(grid)
        times = start + grid
        desired = np.stack(
            [np.asarray(frame.q0(t), dtype=np.float64) + frame.offsets(t, a) for t in times]
        )
        z_path = desired + w
        th_path = _headings(times, z_path, th, radius)
        ts.append(times)
        ws.append(w)
        zs.append(z_path)
        ds.append(desired)
        ths.append(th_path)
        z, th = z_path[-1], th_path[-1]
        if not traj.success:
            break
    return FormationRun(
        t=np.concatenate(ts),
        w=np.concatenate(ws),
        z=np.concatenate(zs),
        desired=np.concatenate(ds),
        theta=np.concatenate(ths),
        segments=tuple(starts),
        trajectories=tuple(runs),
        status=status,
        success=status == "completed",
        message=message,
    )


def _headings(times: FloatArray, z: FloatArray, theta0: FloatArray, radius: float) -> FloatArray:
    """th' = (-sin th u_1 + cos th u_2)/R along the sampled off-centre paths (u = dz/dt,
    constant between samples for the piecewise-linear w; q_0 and P are sampled finely)."""
    out = [theta0]
    th = theta0
    for k in range(len(times) - 1):
        dt = times[k + 1] - times[k]
        if dt <= 0:
            out.append(th)
            continue
        u = (z[k + 1] - z[k]) / dt

        def rhs(_: float, y: FloatArray, u: FloatArray = u) -> FloatArray:
            return np.asarray((-np.sin(y) * u[:, 0] + np.cos(y) * u[:, 1]) / radius)

        th = solve_ivp(rhs, (0.0, dt), th, method="DOP853", rtol=1e-9, atol=1e-12).y[:, -1]
        out.append(th)
    return np.asarray(out)


OBSERVER_GAINS = ("tree", "equal")
"""How observer gains are spread: ``tree`` (default) or ``equal`` (the formation paper)."""


def observer_gains(
    links: NDArray[np.bool_],
    sees_leader: NDArray[np.bool_],
    bound: float,
    *,
    margin: float = 0.5,
    mode: str = "tree",
) -> tuple[FloatArray, FloatArray]:
    """Gains of the distributed observers (59)-(61) meeting the formation paper's (12)-(13).

    ``equal``: an agent's links share ``(1 + margin) d`` equally (d bounds ``|x_0'|``,
    ``|y_0'|``, ``|th_0'|``) and an informed agent's leader term is
    ``(1 + margin)(d + sum_j a_ij)``.  This meets (12)-(13), but they are not enough: an agent
    between a neighbour ahead and one behind gets cancelling sign terms and stays put (the
    proof's (16) assumes all terms push one way), and an informed agent's lagging neighbours
    pull against the leader.

    ``tree`` (default): informed agents use only the leader term, ``(1 + margin) d``; every other
    agent puts ``(1 + margin) d`` on its parent in a breadth-first tree grown from the informed
    agents over the links present now, so each follows a neighbour nearer the leader faster
    than the leader moves.  Both meet (12)-(13) wherever they can be met; an agent with no path
    to an informed agent at this instant gets nothing
    (:func:`verify.observers.check_observer_gains` says so).
    """
    if mode not in OBSERVER_GAINS:
        raise ValueError(f"mode: unknown {mode!r}; known: {', '.join(OBSERVER_GAINS)}")
    total = (1 + margin) * bound
    if mode == "equal":
        degree = links.sum(axis=1)
        per = np.where(degree > 0, total / np.maximum(degree, 1), 0.0)
        alpha = np.where(links, per[:, None], 0.0)
        alpha0 = np.where(sees_leader, (1 + margin) * (bound + alpha.sum(axis=1)), 0.0)
        return alpha, alpha0
    n = links.shape[0]
    alpha = np.zeros((n, n))
    reached = sees_leader.copy()
    frontier = [int(v) for v in np.flatnonzero(reached)]
    while frontier:
        nxt = []
        for j in frontier:
            for i in np.flatnonzero(links[:, j] & ~reached):  # i receives from j
                alpha[i, j] = total
                reached[i] = True
                nxt.append(int(i))
        frontier = nxt
    return alpha, np.where(sees_leader, total, 0.0)


@dataclass(frozen=True)
class ChainedFormationRun(Result):
    """Theorem 5 run at the sampling instants."""

    STATUSES: ClassVar[tuple[str, ...]] = CHAINED_STATUSES

    t: FloatArray
    poses: FloatArray  # (K+1, N, 3)
    estimates: FloatArray  # (K+1, N, 3) (x_i0, y_i0, th_i0)
    leader: FloatArray  # (K+1, 3) (x_0, y_0, th_0)
    formation_error: FloatArray  # (K+1,) max_i |p_i - q_0 - P_i| with the true frame
    observer_error: FloatArray  # (K+1,) max_i |estimate_i - leader|
    min_cos_theta: float
    observer_gains: FloatArray  # (K, N, N) alpha_ij at each sampling instant
    leader_gains: FloatArray  # (K, N) alpha_i0
    sees_leader: NDArray[np.bool_]  # (N,)
    leader_rates: float  # d, the bound of (12)-(13)


def chained_formation(
    sequence: SwitchingSequence,
    leader: Callable[[float], ArrayLike],
    leader_rates: float,
    sees_leader: ArrayLike,
    alpha: ArrayLike,
    poses: ArrayLike,
    *,
    sample_time: float = 0.1,
    a2: float = 0.2,
    horizon: float = 60.0,
    singular_cos: float = 1e-3,
    rebase: bool = False,
    observer_margin: float = 0.5,
    observer_mode: str = "tree",
    progress: Callable[[float], None] | None = None,
) -> ChainedFormationRun:
    """Theorem 5 (report (62)-(70)) with the distributed finite-time observers.

    ``leader(t) -> (x_0, y_0, th_0)``; ``leader_rates`` bounds ``|x_0'|``, ``|y_0'|``, ``|th_0'|``
    (the d of (12)-(13)); ``alpha`` (N, 2) the formation parameters of (67).  Observers update by
    (68)-(70) with :func:`observer_gains`; the chained form ``z = (x, tan th, y)`` moves by the
    exact period map (:func:`optcoord.apps.coverage.chained_period`).

    The chained form is singular at th = +-pi/2.  The run stops with status ``singular`` (its
    time in the message) when cos th falls below ``singular_cos`` for some robot.  With
    ``rebase=True`` each robot's chained form is written in a frame rotated by the current
    estimate th_i0 at every sampling instant (the documented remedy): the headings the form
    sees are then relative to the estimated path direction.

    ``observer_margin``: the observer gains total ``(1 + margin) d``.  (12)-(13) ask for more
    than d at every instant; an agent with no neighbour at an instant cannot meet (13) and
    falls behind the leader there, so with intermittent links the margin must outweigh the
    time spent disconnected (the observer gains of every instant are in ``observer_gains``
    and ``leader_gains``, for :func:`verify.observers.check_observer_gains`).  ``progress`` is
    called with each sampling instant's time.
    """
    # Long on purpose: the sampled loop of Theorem 5 (leader, observers (68)-(70), targets (67),
    # chained inputs) shares per-step state and reads in the report's order.
    from optcoord.apps.coverage import chained_period

    q = np.asarray(poses, dtype=np.float64)
    a_form = np.asarray(alpha, dtype=np.float64)
    s_lead = np.asarray(sees_leader, dtype=bool)
    n = q.shape[0]
    est = np.tile(np.zeros(3), (n, 1))
    est[s_lead] = np.asarray(leader(0.0), dtype=np.float64)  # informed agents start informed
    steps = round(horizon / sample_time)
    w = 2 * np.pi / sample_time
    ts, all_poses, all_est, all_lead, f_err, o_err = [], [], [], [], [], []
    gains_obs: list[FloatArray] = []
    gains_lead: list[FloatArray] = []
    status, message, min_cos = "completed", f"simulated to t = {horizon:g} s", 1.0
    for k in range(steps + 1):
        t = k * sample_time
        if progress is not None:
            progress(t)
        lead = np.asarray(leader(t), dtype=np.float64)
        e1 = np.array([np.cos(lead[2]), np.sin(lead[2])])
        e2 = np.array([-np.sin(lead[2]), np.cos(lead[2])])
        desired = lead[:2] + a_form[:, :1] * e1 + a_form[:, 1:] * e2
        ts.append(t)
        all_poses.append(q.copy())
        all_est.append(est.copy())
        all_lead.append(lead)
        f_err.append(float(np.linalg.norm(q[:, :2] - desired, axis=1).max()))
        o_err.append(float(np.abs(est - lead).max()))
        if k == steps:
            break
        links = sequence.matrices[sequence.index_at_time(t)].to_dense().astype(bool)
        np.fill_diagonal(links, False)
        a_obs, a_lead = observer_gains(
            links, s_lead, leader_rates, margin=observer_margin, mode=observer_mode
        )
        gains_obs.append(a_obs)
        gains_lead.append(a_lead)
        # observers (68)-(70): sgn at t_k, held over the interval
        drive = (a_obs[:, :, None] * np.sign(est[None, :, :] - est[:, None, :])).sum(axis=1)
        drive += (a_lead * s_lead)[:, None] * np.sign(lead[None, :] - est)
        est_next = est + sample_time * drive

        def targets(e: FloatArray) -> FloatArray:
            c, s = np.cos(e[:, 2]), np.sin(e[:, 2])
            return np.column_stack(
                [
                    e[:, 0] + a_form[:, 0] * c - a_form[:, 1] * s,
                    e[:, 1] + a_form[:, 0] * s + a_form[:, 1] * c,
                ]
            )  # (67)

        d_now, d_next = targets(est), targets(est_next)
        g = (links | np.eye(n, dtype=bool)).astype(float)
        g /= g.sum(axis=1, keepdims=True)
        rot = est[:, 2] if rebase else np.zeros(n)
        c, s = np.cos(rot), np.sin(rot)

        heading = q[:, 2] - rot
        cos_h = np.cos(heading)
        min_cos = min(min_cos, float(np.abs(cos_h).min()))
        if float(np.abs(cos_h).min()) < singular_cos:
            status = "singular"
            i = int(np.argmin(np.abs(cos_h)))
            message = (
                f"robot {i}: cos(theta) = {cos_h[i]:.2g} at t = {t:g} s - the chained form "
                "z2 = tan(theta) is singular at theta = +-pi/2"
            )
            break
        err = _rotate(q[:, :2] - d_now, c, -s)  # x_j - x_j^d(k), in the local frames
        move = _rotate(d_next - q[:, :2], c, -s)  # x_i^d(k+1) - x_i
        # sum_j G_ij [x_j - x_i - x_j^d(k) + x_i^d(k+1)] = (G err)_i + x_i^d(k+1) - x_i, as G
        # is row-stochastic (64), (66)
        delta = g @ err + move
        z = np.column_stack([np.zeros(n), np.tan(heading), np.zeros(n)])
        a1 = delta[:, 0] / sample_time  # (64)
        b1 = (g @ np.tan(heading) - np.tan(heading)) / sample_time  # (65)
        b2 = (
            2
            * w
            / (a2 * sample_time)
            * (
                delta[:, 1]
                - a1 * b1 * sample_time**2 / 2
                - a1 * z[:, 1] * sample_time
                + a2 * b1 * sample_time / w
            )
        )  # (66)
        zn = chained_period(z, a1, a2, b1, b2, sample_time)
        step_local = np.column_stack([zn[:, 0], zn[:, 2]])
        step = _rotate(step_local, c, s)
        q = np.column_stack([q[:, :2] + step, rot + np.arctan(zn[:, 1])])
        est = est_next
    return ChainedFormationRun(
        status,
        status == "completed",
        message,
        np.asarray(ts),
        np.asarray(all_poses),
        np.asarray(all_est),
        np.asarray(all_lead),
        np.asarray(f_err),
        np.asarray(o_err),
        min_cos,
        np.asarray(gains_obs).reshape(-1, len(s_lead), len(s_lead)),
        np.asarray(gains_lead).reshape(-1, len(s_lead)),
        np.asarray(s_lead, dtype=bool),
        float(leader_rates),
    )


def _rotate(v: FloatArray, c: FloatArray, s: FloatArray) -> FloatArray:
    """Rotate each row of v by the angle with cosine c and sine s."""
    return np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]])


def to_chained(poses: ArrayLike, *, tol: float = 1e-6) -> FloatArray:
    """The chained-form state ``(x, tan th, y)`` of unicycle poses (N, 3).

    Singular at th = +-pi/2 (and it represents only headings in (-pi/2, pi/2)): a pose with
    ``cos th < tol`` is a :class:`~optcoord.errors.DimensionError` naming the robot.
    """
    q = np.atleast_2d(np.asarray(poses, dtype=np.float64))
    bad = np.flatnonzero(np.cos(q[:, 2]) < tol)
    if bad.size:
        i = int(bad[0])
        raise DimensionError(
            f"robot {i}: theta = {q[i, 2]:.6g} is at or beyond the chained "
            "form's singularity theta = +-pi/2"
        )
    return np.column_stack([q[:, 0], np.tan(q[:, 2]), q[:, 1]])


def from_chained(z: ArrayLike) -> FloatArray:
    """Unicycle poses (x, y, arctan z2) from the chained-form state."""
    zz = np.atleast_2d(np.asarray(z, dtype=np.float64))
    return np.column_stack([zz[:, 0], zz[:, 2], np.arctan(zz[:, 1])])


def chained_inputs(
    theta: ArrayLike, v: ArrayLike, w: ArrayLike, *, tol: float = 1e-6
) -> FloatArray:
    """(u1, u2) = (v cos th, w / cos^2 th), the chained-form inputs; singular at cos th = 0."""
    th = np.asarray(theta, dtype=np.float64)
    c = np.cos(th)
    if np.any(np.abs(c) < tol):
        raise DimensionError("chained inputs: cos(theta) = 0 is the singularity of the form")
    return np.column_stack([np.asarray(v) * c, np.asarray(w) / c**2])


def unicycle_from_chained_inputs(
    theta: ArrayLike, u: ArrayLike, *, tol: float = 1e-6
) -> FloatArray:
    """(v, w) = (u1 / cos th, u2 cos^2 th), the inverse of :func:`chained_inputs`."""
    th = np.asarray(theta, dtype=np.float64)
    uu = np.asarray(u, dtype=np.float64)
    c = np.cos(th)
    if np.any(np.abs(c) < tol):
        raise DimensionError("chained inputs: cos(theta) = 0 is the singularity of the form")
    return np.column_stack([uu[:, 0] / c, uu[:, 1] * c**2])
