"""Symbolic multiagent Hamiltonians and residuals (report (24)-(33); approximate-PI paper).

:class:`Residuals` derives with CasADi, for a
:class:`~optcoord.optimal.network_ocp.NetworkOCP` and value approximators
``V_i = Phi_i(X)^T theta_i`` (X the stacked network state):

* the Hamiltonian ``H_i = r_i(X, u_i) + dV_i/dX . X'(X, U)`` (report (11)/(24));
* the minimising control ``u_i* = -1/2 R_i^{-1} g_i(x_i)^T dV_i/dx_i`` ((13), (27), (30));
* the HJB residual ((14)/(28)) - H_i with u_i = u_i* and the neighbours at their policies;
* the policy-evaluation regression of (15)/(29): ``H_i = row(X) . theta_i - target(X)``, linear
  in theta_i, where ``dV_i/dX . X'`` includes the coupling terms ``dV_i/dx_j (f_j + g_j u_j)``
  (the reading of (24), (28) listed in the report's README: dV_i/dx_j, not dV_i/dx_i);
* the integral Bellman regression of (19)/(33): ``z = int_t^{t+T} r_i dt`` and
  ``Psi = Phi_i(X(t)) - Phi_i(X(t+T))`` along the closed loop (CasADi's CVODES integrator).

All are CasADi Functions of one sample; ``.map(S)`` evaluates batches (columns).
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from optcoord.errors import DimensionError
from optcoord.optimal.bases import Basis
from optcoord.optimal.ocp import OptimalControlProblem

__all__ = ["Residuals"]

FloatArray = NDArray[np.float64]


class Residuals:
    """CasADi Functions of the residuals for one OCP and one basis per agent."""

    def __init__(self, ocp: OptimalControlProblem, bases: Sequence[Basis]) -> None:
        if len(bases) != ocp.n_agents:
            raise DimensionError(f"bases: expected {ocp.n_agents}, got {len(bases)}")
        self.ocp = ocp
        self.bases = tuple(bases)
        self.x = ca.SX.sym("X", ocp.state_size)
        self.phi = [b.casadi(self.x, ocp.leader_state(self.x)) for b in bases]
        self.dphi = [ca.jacobian(p, self.x) for p in self.phi]  # (l_i, Nn)
        self._improved: tuple[ca.SX, list[ca.SX], ca.SX] | None = None
        self._cache: dict[tuple[object, ...], ca.Function] = {}
        self._last_joint: tuple[tuple[ca.Function, ...], list[ca.SX], ca.SX] | None = None

    def value(self, i: int) -> ca.Function:
        """``(X, theta_i) -> V_i``."""
        theta = ca.SX.sym("theta", self.bases[i].size)
        return ca.Function(f"V{i}", [self.x, theta], [ca.dot(self.phi[i], theta)])

    def features(self, i: int) -> ca.Function:
        """``X -> Phi_i(X)``."""
        return ca.Function(f"Phi{i}", [self.x], [self.phi[i]])

    def minimizer(self, i: int) -> ca.Function:
        """``(X, theta_i) -> u_i* = -1/2 R_i^{-1} G_i(X)^T dV_i/dX`` (report (30)): G_i is
        agent i's input matrix in X (g_i(x_i) in its own block), or a game player's g_k."""
        theta = ca.SX.sym("theta", self.bases[i].size)
        return ca.Function(f"u{i}", [self.x, theta], [self._minimizing(i, theta)])

    def _minimizing(self, i: int, theta: ca.SX) -> ca.SX:
        grad = self.dphi[i].T @ theta
        return -0.5 * ca.solve(ca.DM(self.ocp.r[i]), self.ocp.input_matrix(i, self.x).T @ grad)

    def improved(self) -> tuple[ca.SX, list[ca.SX], ca.SX]:
        """The joint policy of policy improvement (30) with its weights as symbols, built once:
        ``(Theta, [u_j*(X, theta_j)], X'(X, U*))``, Theta the stacked ``theta_j``.  Every
        iteration after the first evaluates the Functions below at new numbers in place of
        composing new policies into the network's dynamics (O(N) symbolic work, once)."""
        if self._improved is None:
            thetas = [ca.SX.sym(f"theta{j}", b.size) for j, b in enumerate(self.bases)]
            us = [self._minimizing(j, th) for j, th in enumerate(thetas)]
            self._improved = (ca.vertcat(*thetas), us, self.ocp.dynamics(self.x, us))
        return self._improved

    def improved_regression(self, i: int) -> ca.Function:
        """``(X, Theta) -> (row, target)``: :meth:`evaluation_regression` for the improved
        joint policy with weights Theta (cached)."""
        key: tuple[object, ...] = ("regression", i)
        if key not in self._cache:
            theta, us, xdot = self.improved()
            row = self.dphi[i] @ xdot
            target = -self.ocp.running_cost(i, self.x, us[i], us)
            self._cache[key] = ca.Function(f"eval{i}", [self.x, theta], [row, target])
        return self._cache[key]

    def _inputs(self, policies: Sequence[ca.Function]) -> list[ca.SX]:
        return [p(self.x) for p in policies]

    def _closed_loop(self, policies: Sequence[ca.Function]) -> tuple[list[ca.SX], ca.SX]:
        """``(U(X), X'(X, U(X)))`` of a joint policy, composed once for all agents' regressions
        (remembered for the last joint policy asked, which it keeps alive)."""
        known = self._last_joint
        if (
            known is None
            or len(known[0]) != len(policies)
            or any(a is not b for a, b in zip(known[0], policies, strict=True))
        ):
            us = self._inputs(policies)
            known = self._last_joint = (tuple(policies), us, self.ocp.dynamics(self.x, us))
        return known[1], known[2]

    def hamiltonian(self, i: int) -> ca.Function:
        """``(X, U..., theta_i) -> H_i``: every agent's input free."""
        ocp = self.ocp
        us = [ca.SX.sym(f"u{j}", m) for j, m in enumerate(ocp.input_sizes)]
        theta = ca.SX.sym("theta", self.bases[i].size)
        h = ocp.running_cost(i, self.x, us[i], us) + ca.dot(
            self.dphi[i].T @ theta, ocp.dynamics(self.x, us)
        )
        return ca.Function(f"H{i}", [self.x, *us, theta], [h])

    def hjb_residual(self, i: int, policies: Sequence[ca.Function]) -> ca.Function:
        """``(X, theta_i) -> H_i(X, u_i*(X, theta_i), u_{-i}(X))`` (report (14)/(28))."""
        theta = ca.SX.sym("theta", self.bases[i].size)
        us = self._inputs(policies)
        us[i] = self.minimizer(i)(self.x, theta)
        h = self.hamiltonian(i)(self.x, *us, theta)
        return ca.Function(f"hjb{i}", [self.x, theta], [h])

    def evaluation_regression(self, i: int, policies: Sequence[ca.Function]) -> ca.Function:
        """``X -> (row, target)`` with the policy-evaluation residual (15)/(29)
        ``H_i = row . theta_i - target`` for the joint policy ``policies``."""
        us, xdot = self._closed_loop(policies)
        row = self.dphi[i] @ xdot
        target = -self.ocp.running_cost(i, self.x, us[i], us)
        return ca.Function(f"eval{i}", [self.x], [row, target])

    def integral_regression(
        self, i: int, policies: Sequence[ca.Function], horizon: float, *, probing: float = 0.0
    ) -> ca.Function:
        """``(X(t), phases) -> (Psi, z, X(t + T))`` of the integral Bellman equation (19)/(33)
        over [t, t + T].

        ``z = int r_i dt`` and ``Psi = Phi_i(X(t)) - Phi_i(X(t + T))``, integrated by CVODES
        (tolerances 1e-12) along the closed loop of ``policies``.  With ``probing`` > 0 every
        input gets the probing signal ``probing * sum_k sin(w_k s + phase_{j,k})`` (s the time
        since t, w = 1, 3.7, 7.3, 11.1 rad/s; ``phases`` is (N * 4,), one set per agent): the
        data then come from the probed behaviour and the fit is biased by O(probing^2) - the
        usual price of probing noise in on-policy integral RL.
        """
        return self._integral(i, self._inputs(policies), None, horizon, probing)

    def improved_integral(self, i: int, horizon: float, *, probing: float = 0.0) -> ca.Function:
        """``(X(t), phases, Theta) -> (Psi, z, X(t + T))``: :meth:`integral_regression` for the
        improved joint policy with weights Theta (one integrator, cached)."""
        key: tuple[object, ...] = ("integral", i, float(horizon), float(probing))
        if key not in self._cache:
            theta, us, _ = self.improved()
            self._cache[key] = self._integral(i, list(us), theta, horizon, probing)
        return self._cache[key]

    def improved_cost(self, i: int) -> ca.Function:
        """``(X, Theta) -> r_i`` under the improved joint policy (cached)."""
        key: tuple[object, ...] = ("cost", i)
        if key not in self._cache:
            theta, us, _ = self.improved()
            cost = self.ocp.running_cost(i, self.x, us[i], us)
            self._cache[key] = ca.Function(f"r{i}", [self.x, theta], [cost])
        return self._cache[key]

    def _integral(
        self, i: int, us: list[ca.SX], theta: ca.SX | None, horizon: float, probing: float
    ) -> ca.Function:
        ocp = self.ocp
        cost, clock = ca.SX.sym("c"), ca.SX.sym("s")
        phases = ca.SX.sym("phases", 4 * ocp.n_agents)
        if probing > 0:
            omegas = (1.0, 3.7, 7.3, 11.1)
            us = [
                u
                + probing * sum(ca.sin(w * clock + phases[4 * j + k]) for k, w in enumerate(omegas))
                for j, u in enumerate(us)
            ]
        params = phases if theta is None else ca.vertcat(phases, theta)
        ode = {
            "x": ca.vertcat(self.x, cost, clock),
            "p": params,
            "ode": ca.vertcat(ocp.dynamics(self.x, us), ocp.running_cost(i, self.x, us[i], us), 1),
        }
        flow = ca.integrator(
            f"flow{i}",
            "cvodes",
            ode,
            0.0,
            horizon,
            {"abstol": 1e-13, "reltol": 1e-12, "show_eval_warnings": False},
        )
        end = flow(x0=ca.vertcat(self.x, 0, 0), p=params)["xf"]
        nx = self.x.shape[0]
        psi = self.phi[i] - ca.substitute(self.phi[i], self.x, end[:nx])
        inputs = [self.x, phases] if theta is None else [self.x, phases, theta]
        return ca.Function(f"bellman{i}", inputs, [psi, end[nx], end[:nx]])
