"""Coverage control by the gradient law (report (73)-(80); deployment paper (4)-(10), Alg. 1).

Unicycles (report (71)) drive their off-centre points ``p_i = (x_i + b cos th_i,
y_i + b sin th_i)`` (74)-(75), for which ``p_i' = T(th_i) [v_i, w_i]`` (76).  At every sampling
instant k T_s each robot computes its Voronoi cell from the robots within its range
(:mod:`optcoord.apps.coverage_geometry`), its mass and centroid, and applies, held over the
sampling interval,

    u_i = min(k M_i, 1/T_s) (C_i - p_i),   [v_i, w_i] = T(th_i)^{-1} u_i,

the negative gradient of the cost (73), its step capped so that no robot passes its centroid
within a sampling interval (the reading under which the sampled law provably decreases (73)).
The linearising loop runs continuously with u_i held, so the off-centre points move on straight
segments (:func:`follow_point`, exact).  (The report's (77) writes ``-int (q - p_i) phi dq``,
whose sign points away from the centroid: dJ/dp_i = int (p_i - q) phi dq = M_i (p_i - C_i), so
the descent direction is M_i (C_i - p_i); that is the reading used.)  The run stops by
Algorithm 1's rule: every centroid moved by at most sqrt(epsilon) since the last step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.apps.coverage_geometry import (
    Density,
    Polygon,
    cell_moments,
    coverage_cost,
    voronoi_cells,
)
from optcoord.apps.coverage_sensing import sensed_cell_moments, sensed_coverage_cost
from optcoord.errors import DimensionError
from optcoord.results import Result

__all__ = [
    "DEPLOY_STATUSES",
    "ChainedDeploymentResult",
    "DeploymentResult",
    "chained_period",
    "deploy_chained",
    "deploy_gradient",
    "follow_point",
    "off_centre",
    "unicycle_arc",
]

DEPLOY_STATUSES = ("converged", "max_steps", "collision", "singular")
"""Statuses of a deployment: the gradient law ends ``converged``, ``max_steps`` or
``collision``; the chained-form law ``converged``, ``max_steps`` or ``singular``."""

FloatArray = NDArray[np.float64]


def off_centre(poses: FloatArray, offset: float) -> FloatArray:
    """The off-centre points (74)-(75) of poses (N, 3) = (x, y, theta)."""
    return np.column_stack(
        [poses[:, 0] + offset * np.cos(poses[:, 2]), poses[:, 1] + offset * np.sin(poses[:, 2])]
    )


def unicycle_arc(poses: FloatArray, v: FloatArray, w: FloatArray, dt: float) -> FloatArray:
    """Exact unicycle motion (71) over dt with constant (v, w): arcs, or lines when w = 0."""
    x, y, th = poses[:, 0], poses[:, 1], poses[:, 2]
    th_new = th + w * dt
    straight = np.abs(w) < 1e-12
    safe = np.where(straight, 1.0, w)
    x_new = np.where(
        straight, x + v * dt * np.cos(th), x + v / safe * (np.sin(th_new) - np.sin(th))
    )
    y_new = np.where(
        straight, y + v * dt * np.sin(th), y - v / safe * (np.cos(th_new) - np.cos(th))
    )
    return np.column_stack([x_new, y_new, th_new])


def follow_point(poses: FloatArray, u: FloatArray, offset: float, dt: float) -> FloatArray:
    """The unicycles over dt under the continuous linearising loop ``[v, w] = T(th)^{-1} u``
    with u held: the off-centre points move exactly by ``u dt``, and the heading obeys
    ``th' = (|u|/b) sin(phi - th)`` (phi the direction of u), solved in closed form by
    ``tan((th - phi)/2) = tan((th0 - phi)/2) exp(-|u| t / b)``."""
    p_new = off_centre(poses, offset) + u * dt
    speed = np.linalg.norm(u, axis=1)
    phi = np.arctan2(u[:, 1], u[:, 0])
    delta = np.angle(np.exp(1j * (poses[:, 2] - phi)))  # in (-pi, pi]
    moving = speed > 0
    decay = np.exp(-speed * dt / offset)
    # delta = +-pi is the unstable equilibrium (heading exactly backwards): it stays there
    new_delta = np.where(
        np.abs(np.abs(delta) - np.pi) < 1e-15, delta, 2 * np.arctan(np.tan(delta / 2) * decay)
    )
    theta = np.where(moving, phi + new_delta, poses[:, 2])
    centre = p_new - offset * np.column_stack([np.cos(theta), np.sin(theta)])
    return np.column_stack([centre, theta])


@dataclass(frozen=True)
class DeploymentResult(Result):
    """A deployment run, sampled at the sampling instants."""

    t: FloatArray
    poses: FloatArray  # (K+1, N, 3)
    points: FloatArray  # (K+1, N, 2) off-centre points
    centroids: FloatArray  # (K+1, N, 2)
    cost: FloatArray  # (K+1,) the cost (73) of the cells used at each instant
    cells: tuple[FloatArray, ...]  # the final cells


def deploy_gradient(
    region: Polygon,
    poses: ArrayLike,
    *,
    offset: float = 0.1,
    gain: float = 1.0,
    sample_time: float = 0.1,
    max_steps: int = 2000,
    epsilon: float = 1e-12,
    comm_range: float = np.inf,
    density: Density | None = None,
    sensing_range: float = np.inf,
    progress: Callable[[int], None] | None = None,
) -> DeploymentResult:
    """Run the sampled gradient deployment from unicycle poses (N, 3).

    With a finite ``sensing_range`` r_s each robot uses the moments of its sensed cell
    V_i ∩ B(p_i, r_s) and the cost is the limited-range cost J_r
    (:mod:`optcoord.apps.coverage_sensing`); take ``comm_range`` >= 2 r_s for exact cells.

    ``region`` may be non-convex (a simple :class:`~optcoord.apps.coverage_geometry.Polygon`):
    a cell's centroid may then lie outside Q, and a robot that follows it leaves Q for a
    while.  The cost still never rises under the capped step: the descent argument (each
    robot moves towards the centroid of its own cell, no further) does not use convexity.  A
    limited sensing range needs a convex region.

    Statuses: ``converged`` (Algorithm 1's stopping rule), ``max_steps``, or ``collision``
    (two off-centre points met: the message names the robots and the time).  ``progress`` is
    called with each sampling step's number.
    """
    q = np.asarray(poses, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 3 or not np.all(np.isfinite(q)):
        raise DimensionError(f"poses: expected finite (N, 3) (x, y, theta), got {q.shape}")
    if not (offset > 0 and gain > 0 and sample_time > 0 and sensing_range > 0):
        raise DimensionError("offset, gain, sample_time and sensing_range must be > 0")
    if np.isfinite(sensing_range) and not region.convex:
        raise DimensionError(
            "sensing_range: a limited sensing range needs a convex region (the sensed cells "
            "are integrated along rays that must cross the cell once)"
        )
    ts, all_poses, all_points, all_centroids, costs = [], [], [], [], []
    previous = None
    status, message = "max_steps", ""
    cells: list[FloatArray] = []
    for k in range(max_steps + 1):
        p = off_centre(q, offset)
        met = _met(p, k * sample_time)
        if met:
            status, message = "collision", met
            break
        if progress is not None:
            progress(k)
        cells, centroids, masses, cost = _cells(p, region, comm_range, sensing_range, density)
        ts.append(k * sample_time)
        all_poses.append(q)
        all_points.append(p)
        all_centroids.append(centroids)
        costs.append(cost)
        if (
            previous is not None
            and float(np.max(np.sum((centroids - previous) ** 2, axis=1))) <= epsilon
        ):
            status = "converged"
            break
        if k == max_steps:
            break
        previous = centroids
        # (77) with the step capped at the centroid: k M_i T_s <= 1 keeps every step a descent
        # step of (73) (a relaxed Lloyd step), whatever the gain
        rate = np.minimum(gain * masses, 1.0 / sample_time)
        u = rate[:, None] * (centroids - p)
        q = follow_point(q, u, offset, sample_time)
    if status == "converged":
        message = f"centroids settled after {len(ts) - 1} steps"
    elif status == "max_steps":
        message = f"no convergence in {max_steps} steps"
    return DeploymentResult(
        status,
        status == "converged",
        message,
        np.asarray(ts),
        np.asarray(all_poses),
        np.asarray(all_points),
        np.asarray(all_centroids),
        np.asarray(costs),
        tuple(cells),
    )


def _met(p: FloatArray, t: float) -> str:
    """Why two off-centre points count as met at time t (within 1e-9 of the scale), or ""."""
    gaps = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1) + np.eye(len(p))
    if gaps.min() >= 1e-9 * (1.0 + float(np.abs(p).max())):
        return ""
    i, j = (int(v) for v in np.argwhere(gaps == gaps.min())[0])
    return (
        f"robots {i} and {j} reached the same point at t = {t:g} s "
        "(with a limited range they may not see each other in time)"
    )


def _cells(
    p: FloatArray,
    region: Polygon,
    comm_range: float,
    sensing_range: float,
    density: Density | None,
) -> tuple[list[FloatArray], FloatArray, FloatArray, float]:
    """The cells from the neighbours within ``comm_range``, the centroids and masses of the
    cells (sensed parts, with a finite ``sensing_range``), and the cost (73) or J_r."""
    cells = voronoi_cells(p, region, comm_range=comm_range)
    moments = [
        sensed_cell_moments(c, pi, sensing_range, density) for c, pi in zip(cells, p, strict=True)
    ]
    cost = (
        coverage_cost(p, cells, density)
        if not np.isfinite(sensing_range)
        else sensed_coverage_cost(p, cells, sensing_range, region, density)
    )
    centroids = np.array([m.centroid for m in moments])
    return cells, centroids, np.array([m.mass for m in moments]), cost


@dataclass(frozen=True)
class ChainedDeploymentResult(Result):
    """A run of the consensus-based centroid control (deployment paper (15)-(20))."""

    t: FloatArray
    poses: FloatArray  # (K+1, N, 3) (x, y, theta), theta in (-pi/2, pi/2)
    centroids: FloatArray  # (K+1, N, 2)
    cost: FloatArray  # (K+1,)
    min_cos_theta: float


def chained_period(
    z: FloatArray,
    a1: FloatArray,
    a2: float,
    b1: FloatArray,
    b2: FloatArray,
    period: float,
    tau: float | None = None,
) -> FloatArray:
    """Exact chained-form state after ``tau`` (default one period) of (15)-(16):
    z1' = u1, z2' = u2, z3' = z2 u1 with u1 = a1 + a2 sin(w s), u2 = b1 + b2 cos(w s), w = 2pi/T.
    """
    t = period if tau is None else tau
    w = 2 * np.pi / period
    z1 = z[:, 0] + a1 * t + a2 / w * (1 - np.cos(w * t))
    z2 = z[:, 1] + b1 * t + b2 / w * np.sin(w * t)
    # z3' = (z2_0 + b1 s + (b2/w) sin ws)(a1 + a2 sin ws), integrated term by term
    s, c = np.sin(w * t), np.cos(w * t)
    i_sin = (1 - c) / w  # int sin
    i_s_sin = (s / w - t * c) / w  # int s sin
    i_sin2 = t / 2 - np.sin(2 * w * t) / (4 * w)  # int sin^2
    z3 = (
        z[:, 2]
        + z[:, 1] * (a1 * t + a2 * i_sin)
        + b1 * (a1 * t * t / 2 + a2 * i_s_sin)
        + (b2 / w) * (a1 * i_sin + a2 * i_sin2)
    )
    return np.column_stack([z1, z2, z3])


def deploy_chained(
    region: Polygon,
    poses: ArrayLike,
    *,
    sample_time: float = 0.1,
    a2: float = 0.5,
    max_steps: int = 500,
    epsilon: float = 1e-12,
    comm_range: float = np.inf,
    density: Density | None = None,
    singular_cos: float = 1e-3,
    progress: Callable[[int], None] | None = None,
) -> ChainedDeploymentResult:
    """The deployment paper's consensus-based centroid control in chained form (12)-(20).

    ``z = (x, tan th, y)``; per sampling period T_s, (17)-(19) with the row-stochastic
    G_ij = c_ij / sum_eta c_i,eta of the range topology (c_ii = 1); the period map is exact
    (:func:`chained_period`).  Over a period it is a consensus step on (x_i - C_i,x),
    tan(th_i) and (y_i - C_i,y) - so the robots agree on their offsets from their centroids,
    which need not be zero (reported by the studies, not hidden).

    The chained form is singular at th = +-pi/2 (z2 = tan th): a start with cos th <= 0 is the
    status ``singular`` (this form cannot represent a robot facing backwards); along the run
    the smallest cos th is reported, and ``singular`` when it falls below ``singular_cos``.
    """
    # Long on purpose: one step of the deployment paper's Algorithm 1 (cells, consensus step
    # (17)-(19), chained inputs, singularity test) shares per-step state; split, it would pass
    # eight arrays around.
    q = np.asarray(poses, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 3:
        raise DimensionError(f"poses: expected (N, 3), got {q.shape}")
    n = q.shape[0]
    bad = np.flatnonzero(np.cos(q[:, 2]) <= singular_cos)
    empty = np.zeros((0, n, 2))
    if bad.size:
        i = int(bad[0])
        return ChainedDeploymentResult(
            "singular",
            False,
            f"robot {i} starts at theta = {q[i, 2]:.3g}: the chained form "
            "z2 = tan(theta) needs |theta| < pi/2",
            np.zeros(1),
            q[None],
            empty,
            np.zeros(1),
            float(np.cos(q[:, 2]).min()),
        )
    z = np.column_stack([q[:, 0], np.tan(q[:, 2]), q[:, 1]])
    ts, all_poses, all_centroids, costs = [], [], [], []
    w = 2 * np.pi / sample_time
    status, message, min_cos, previous = "max_steps", "", 1.0, None
    for k in range(max_steps + 1):
        if progress is not None:
            progress(k)
        pos = np.column_stack([z[:, 0], z[:, 2]])
        theta = np.arctan(z[:, 1])
        cells = voronoi_cells(pos, region, comm_range=comm_range)
        centroids = np.array([cell_moments(c, density).centroid for c in cells])
        ts.append(k * sample_time)
        all_poses.append(np.column_stack([pos, theta]))
        all_centroids.append(centroids)
        costs.append(coverage_cost(pos, cells, density))
        min_cos = min(min_cos, float(np.cos(theta).min()))
        if min_cos < singular_cos:
            status, message = "singular", f"cos(theta) fell to {min_cos:.3g} at t = {ts[-1]:g}"
            break
        if (
            previous is not None
            and float(np.max(np.sum((centroids - previous) ** 2, axis=1))) <= epsilon
        ):
            status, message = "converged", f"centroids settled after {k} steps"
            break
        if k == max_steps:
            message = f"no convergence in {max_steps} steps"
            break
        previous = centroids
        d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
        c_mat = (d <= comm_range).astype(float)
        g = c_mat / c_mat.sum(axis=1, keepdims=True)  # (20)
        off_x, off_y = z[:, 0] - centroids[:, 0], z[:, 2] - centroids[:, 1]
        a1 = (g @ off_x - off_x) / sample_time  # (17)
        b1 = (g @ z[:, 1] - z[:, 1]) / sample_time  # (18)
        target3 = g @ off_y - off_y
        b2 = (
            2
            * w
            / (a2 * sample_time)
            * (
                target3
                - a1 * b1 * sample_time**2 / 2
                - a1 * z[:, 1] * sample_time
                + a2 * b1 * sample_time / w
            )
        )  # (19)
        z = chained_period(z, a1, a2, b1, b2, sample_time)
    return ChainedDeploymentResult(
        status,
        status == "converged",
        message,
        np.asarray(ts),
        np.asarray(all_poses),
        np.asarray(all_centroids),
        np.asarray(costs),
        min_cos,
    )
