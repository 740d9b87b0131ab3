"""Adaptive consensus tracking (report Sec. 5.3, Theorem 4, (42)-(52)).

Agents ``x_i' = a_i x_i + g_i u_i`` with unknown a_i (g_i = 1 in the report's derivation; a
known g_i divides the control), a leader ``x_0' = a_0 x_0 + phi(t)^T w`` with unknown a_0 < 0
and w, the control (44) ``u_i = (a^_i x_i + phi(t)^T w^_i) / g_i`` and the adaptive laws
(50)-(51) ``a^_i' = x_i e_i / Gamma_a_i``, ``w^_ij' = phi_j e_i / Gamma_w_ij`` with the
consensus error ``e_i = sum_j s_ij (x_j - x_i) + b_i0 (x_0 - x_i)``.

Reading of (47): with ``X~ = x - x_0 1``, ``(L + B) X~ = -e`` (the report drops the sign).  The
Lyapunov function (48) then satisfies (52) ``V' = a_0 X~^T (L + B) X~`` exactly when L + B is
symmetric - an undirected S (:func:`verify.lyapunov.adaptive_lyapunov_identity` proves it
with sympy, and shows the remainder for a directed S).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from optcoord.errors import DimensionError
from optcoord.model.network import Topology
from optcoord.results import Result

__all__ = [
    "ADAPTIVE_STATUSES",
    "AdaptiveRun",
    "AdaptiveTracking",
]

ADAPTIVE_STATUSES = ("completed", "failed")
"""Statuses of :class:`AdaptiveRun`: ``failed`` when the ODE solver does."""

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class AdaptiveRun(Result):
    """A simulated run: samples of the states, leader, estimates, controls and V (48)."""

    STATUSES: ClassVar[tuple[str, ...]] = ADAPTIVE_STATUSES

    t: FloatArray
    x: FloatArray  # (T, N)
    leader: FloatArray  # (T,)
    a_hat: FloatArray  # (T, N)
    w_hat: FloatArray  # (T, N, l)
    u: FloatArray  # (T, N)
    lyapunov: FloatArray  # (T,) V of (48), with the true a_i, a_0, w

    @property
    def tracking_error(self) -> FloatArray:
        """(T, N): x_i - x_0."""
        return np.asarray(self.x - self.leader[:, None])


@dataclass(frozen=True)
class AdaptiveTracking:
    """The plant, the leader and the design of Theorem 4.

    Attributes
    ----------
    a : (N,) true a_i (unknown to the controller; used by the simulation and V only)
    g : (N,) known g_i
    s : (N, N) 0/1 sensing matrix
    pinning : (N,) b_i0 >= 0
    a0 : float, the leader's a_0 < 0 (unknown to the controller)
    w : (l,) the leader's weights (unknown to the controller)
    phi : callable t -> (l,) basis phi(t), known to every agent
    gamma_a : (N,) Gamma_a_i > 0
    gamma_w : (N, l) Gamma_w_ij > 0
    """

    a: FloatArray
    g: FloatArray
    s: FloatArray
    pinning: FloatArray
    a0: float
    w: FloatArray
    phi: Callable[[float], FloatArray]
    gamma_a: FloatArray
    gamma_w: FloatArray

    @classmethod
    def build(
        cls,
        a: ArrayLike,
        s: ArrayLike,
        pinning: ArrayLike,
        a0: float,
        w: ArrayLike,
        phi: Callable[[float], ArrayLike],
        *,
        g: ArrayLike | None = None,
        gain: float = 1.0,
    ) -> AdaptiveTracking:
        """All Gamma equal to 1/gain (the report's k = gain)."""
        av = np.asarray(a, dtype=np.float64)
        n = av.size
        topo = Topology(s)  # validates S
        wv = np.asarray(w, dtype=np.float64)
        if not (a0 < 0) or gain <= 0:
            raise DimensionError("a0 must be < 0 (a stable leader) and gain > 0")
        bv = np.asarray(pinning, dtype=np.float64)
        if topo.n_agents != n or bv.shape != (n,) or np.any(bv < 0):
            raise DimensionError("s must be N x N and pinning N gains >= 0")
        gv = np.ones(n) if g is None else np.asarray(g, dtype=np.float64)
        if np.any(gv == 0):
            raise DimensionError("g: every g_i must be non-zero")
        return cls(
            a=av,
            g=gv,
            s=topo.to_dense().astype(float),
            pinning=bv,
            a0=float(a0),
            w=wv,
            phi=lambda t: np.asarray(phi(t), dtype=np.float64).ravel(),
            gamma_a=np.full(n, 1.0 / gain),
            gamma_w=np.full((n, wv.size), 1.0 / gain),
        )

    @property
    def laplacian_plus_pinning(self) -> FloatArray:
        """L + B with ``L = diag(sum_j s_ij) - S``."""
        return np.asarray(np.diag(self.s.sum(axis=1)) - self.s + np.diag(self.pinning))

    def consensus_error(self, x: FloatArray, x0: float) -> FloatArray:
        """``e_i = sum_j s_ij (x_j - x_i) + b_i0 (x_0 - x_i)``."""
        return np.asarray(self.s @ x - self.s.sum(axis=1) * x + self.pinning * (x0 - x))

    def lyapunov(self, x: FloatArray, x0: float, a_hat: FloatArray, w_hat: FloatArray) -> float:
        """V of (48) with the true parameters: a*_i = a_0 - a_i, w."""
        xt = x - x0
        at = a_hat - (self.a0 - self.a)
        wt = w_hat - self.w[None, :]
        return float(
            0.5 * xt @ self.laplacian_plus_pinning @ xt
            + 0.5 * np.sum(self.gamma_a * at**2)
            + 0.5 * np.sum(self.gamma_w * wt**2)
        )

    def simulate(
        self,
        x_init: ArrayLike,
        leader_init: float,
        *,
        horizon: float,
        a_hat0: ArrayLike | None = None,
        w_hat0: ArrayLike | None = None,
        points: int = 2001,
    ) -> AdaptiveRun:
        """Integrate the closed loop (42)-(44), (50)-(51) by DOP853 (tolerances 1e-10)."""
        n, l = self.a.size, self.w.size
        x = np.asarray(x_init, dtype=np.float64)
        ah = np.zeros(n) if a_hat0 is None else np.asarray(a_hat0, dtype=np.float64)
        wh = np.zeros((n, l)) if w_hat0 is None else np.asarray(w_hat0, dtype=np.float64)
        if x.shape != (n,) or ah.shape != (n,) or wh.shape != (n, l):
            raise DimensionError(
                f"initial values: expected x ({n},), a_hat ({n},), w_hat ({n}, {l})"
            )

        def control(t: float, xs: FloatArray, a_hat: FloatArray, w_hat: FloatArray) -> FloatArray:
            return np.asarray((a_hat * xs + w_hat @ self.phi(t)) / self.g)

        def rhs(t: float, z: FloatArray) -> FloatArray:
            xs, x0 = z[:n], z[n]
            a_hat, w_hat = z[n + 1 : 2 * n + 1], z[2 * n + 1 :].reshape(n, l)
            phi = self.phi(t)
            e = self.consensus_error(xs, x0)
            u = control(t, xs, a_hat, w_hat)
            return np.concatenate(
                [
                    self.a * xs + self.g * u,
                    [self.a0 * x0 + phi @ self.w],
                    xs * e / self.gamma_a,
                    (e[:, None] * phi[None, :] / self.gamma_w).ravel(),
                ]
            )

        grid = np.linspace(0.0, horizon, points)
        sol = solve_ivp(
            rhs,
            (0.0, horizon),
            np.concatenate([x, [leader_init], ah, wh.ravel()]),
            t_eval=grid,
            method="DOP853",
            rtol=1e-10,
            atol=1e-12,
        )
        z = sol.y.T
        xs, x0 = z[:, :n], z[:, n]
        a_hat, w_hat = z[:, n + 1 : 2 * n + 1], z[:, 2 * n + 1 :].reshape(-1, n, l)
        u = np.array([control(t, xs[k], a_hat[k], w_hat[k]) for k, t in enumerate(sol.t)])
        v = np.array([self.lyapunov(xs[k], x0[k], a_hat[k], w_hat[k]) for k in range(len(sol.t))])
        return AdaptiveRun(
            t=sol.t,
            x=xs,
            leader=x0,
            a_hat=a_hat,
            w_hat=w_hat,
            u=u,
            lyapunov=v,
            status="completed" if sol.success else "failed",
            success=bool(sol.success),
            message=str(sol.message),
        )
