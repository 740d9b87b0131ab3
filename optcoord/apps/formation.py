"""Formation control of unicycles by the linearised sign law (report Sec. 6.1.1-6.1.3).

* The moving frame (report 6.1.1) of the desired trajectory q_0(t): ``e_1 = q_0'/|q_0'|``,
  ``e_2 = (-e_12, e_11)``; formation offsets (54) ``P_i(t) = a_i1 e_1(t) + a_i2 e_2(t)``.
* The off-centre point (56) ``z_i = (x_i + R cos th_i, y_i + R sin th_i)`` with ``z_i' = u_i``
  and its inverse ``[v, w] = [[cos, sin], [-sin/R, cos/R]] u``.
* The sign law (57)-(58): ``u_i = sum_j alpha_ij sgn(z_j - z_i + P_i - P_j) + q_0' + P_i'``
  componentwise.  In the error coordinates ``w_i = z_i - q_0 - P_i`` this is exactly the
  vector sign consensus ``w_i' = sum_j alpha_ij sgn(w_j - w_i)`` of report (12), so the
  formation is simulated by the exact event-driven simulator with the Theorem 1 gains of
  :mod:`optcoord.gains` (the same alpha in both coordinates, report's guideline 1-4).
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

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from optcoord.errors import DimensionError
from optcoord.gains import GainSettings, GainSynthesizer
from optcoord.network import SwitchingSequence
from optcoord.simulate import simulate_event_driven

__all__ = ["FormationRun", "MovingFrame", "sign_formation", "unicycle_inputs"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MovingFrame:
    """q_0(t) and its derivative (callables t -> (2,)); the frame needs q_0'(t) != 0."""

    q0: Callable[[float], ArrayLike]
    q0_dot: Callable[[float], ArrayLike]

    def axes(self, t: float) -> tuple[FloatArray, FloatArray]:
        """(e_1(t), e_2(t))."""
        d = np.asarray(self.q0_dot(t), dtype=np.float64)
        speed = float(np.linalg.norm(d))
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
class FormationRun:
    """Samples of a formation run."""

    t: FloatArray
    w: FloatArray  # (T, N, 2) error coordinates
    z: FloatArray  # (T, N, 2) off-centre points
    desired: FloatArray  # (T, N, 2) q_0 + P_i
    theta: FloatArray  # (T, N) headings
    segments: tuple[float, ...]
    status: str
    success: bool
    message: str

    @property
    def formation_error(self) -> FloatArray:
        """(T,): the largest deviation from the shape, max_i |w_i - mean_j w_j| (the shape is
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
        traj = simulate_event_driven(local, w0, synth, horizon=end - start)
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
