"""Best responses by direct collocation (CasADi + IPOPT), the optimality reference.

Agent i's optimal control problem with every other agent at its feedback policy *inside the
dynamics*: minimise ``int_0^T r_i(X, u_i) dt (+ V_tail(X(T)))`` subject to
``X' = F(X, u_i, u_{-i}(X))``, ``X(0) = X0``.  Transcription: K mesh intervals of length
h = T/K, on each a Lagrange polynomial of degree d through the collocation points (Legendre or
Radau roots, :func:`casadi.collocation_points`), u_i a variable at every collocation point
(so the control is resolved to the scheme's order, not piecewise constant), the running cost
by the collocation quadrature.  The NLP is built once with X0 as a parameter and re-solved for
new initial states, warm-started from the previous solution.  Only IPOPT's
``Solve_Succeeded`` counts as success; any other return status is reported as failure with
the status, never as a number.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.errors import DimensionError
from optcoord.interrupts import raise_if_interrupted
from optcoord.optimal.ocp import OptimalControlProblem
from optcoord.results import Result

__all__ = ["SCHEMES", "BestResponseResult", "CollocationBestResponse", "CollocationSettings"]

FloatArray = NDArray[np.float64]
SCHEMES = ("legendre", "radau")


@dataclass(frozen=True)
class CollocationSettings:
    """Transcription settings: horizon T, mesh intervals K, degree d, scheme."""

    horizon: float = 20.0
    intervals: int = 200
    degree: int = 3
    scheme: str = "legendre"
    tolerance: float = 1e-10
    max_iterations: int = 500

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme: unknown {self.scheme!r}; known: {', '.join(SCHEMES)}")
        if not (self.horizon > 0 and self.intervals >= 1 and 1 <= self.degree <= 9):
            raise ValueError("horizon > 0, intervals >= 1 and degree in 1..9 are required")


@dataclass(frozen=True)
class BestResponseResult(Result):
    """One best-response solve.

    ``cost`` is NaN unless ``success``; ``status`` is IPOPT's return status.
    """

    cost: float
    running_cost: float
    tail_value: float
    final_running_cost: float
    iterations: int
    t: FloatArray
    x: FloatArray
    u: FloatArray


class CollocationBestResponse:
    """Agent i's best response to the others' feedback policies, as one reusable NLP.

    Parameters
    ----------
    ocp : NetworkOCP
    agent : int
    policies : one CasADi Function ``X -> u_j`` per agent (entry ``agent`` is ignored)
    settings : CollocationSettings
    tail : CasADi Function ``X -> V``, optional
        A terminal value (e.g. the current V_i) added at T.
    policy_parameters : int
        When > 0, the policies are Functions ``(X, P) -> u_j`` with P of that size, a parameter
        of the NLP: one NLP then serves every value of P (``solve(..., parameters=P)``).
    """

    def __init__(
        self,
        ocp: OptimalControlProblem,
        agent: int,
        policies: Sequence[ca.Function],
        *,
        settings: CollocationSettings | None = None,
        tail: ca.Function | None = None,
        policy_parameters: int = 0,
    ) -> None:
        # Long on purpose: builds the one NLP (states, inputs, collocation equations, quadrature,
        # tail) whose pieces share the symbolic grid.
        s = settings or CollocationSettings()
        self.settings, self.ocp, self.agent = s, ocp, agent
        nx, nu = ocp.state_size, ocp.input_sizes[agent]
        x_sym, u_sym = ca.SX.sym("X", nx), ca.SX.sym("u", nu)
        p_sym = ca.SX.sym("P", policy_parameters)
        if policy_parameters:  # policies (X, P) -> u_j: one NLP for every value of P
            inputs = [u_sym if j == agent else p(x_sym, p_sym) for j, p in enumerate(policies)]
        else:
            inputs = [u_sym if j == agent else p(x_sym) for j, p in enumerate(policies)]
        rhs = ca.Function(
            "rhs",
            [x_sym, u_sym, p_sym],
            [ocp.dynamics(x_sym, inputs), ocp.running_cost(agent, x_sym, u_sym, inputs)],
        )
        self._n_p = policy_parameters
        tau = [0.0, *ca.collocation_points(s.degree, s.scheme)]
        c_mat, d_vec, b_vec = _coefficients(tau)
        h = s.horizon / s.intervals
        x0 = ca.MX.sym("X0", nx)
        pp = ca.MX.sym("P", policy_parameters)
        w, g, lbg, ubg = [], [], [], []
        cost: Any = 0
        xk = ca.MX.sym("X_0", nx)
        w.append(xk)
        g.append(xk - x0)
        lbg += [0.0] * nx
        ubg += [0.0] * nx
        xs_start, us = [xk], []
        for k in range(s.intervals):
            uc = [ca.MX.sym(f"U_{k}_{j}", nu) for j in range(1, s.degree + 1)]
            xc = [ca.MX.sym(f"X_{k}_{j}", nx) for j in range(1, s.degree + 1)]
            for u_j, x_j in zip(uc, xc, strict=True):
                w += [u_j, x_j]
            us.append(uc[0])
            points = [xk, *xc]
            end = d_vec[0] * xk
            for j in range(1, s.degree + 1):
                slope = sum(c_mat[r][j] * points[r] for r in range(s.degree + 1))
                f_j, q_j = rhs(points[j], uc[j - 1], pp)
                g.append(h * f_j - slope)
                lbg += [0.0] * nx
                ubg += [0.0] * nx
                end = end + d_vec[j] * points[j]
                cost = cost + b_vec[j] * q_j * h
            xk = ca.MX.sym(f"X_{k + 1}", nx)
            w.append(xk)
            xs_start.append(xk)
            g.append(end - xk)
            lbg += [0.0] * nx
            ubg += [0.0] * nx
        running = cost
        tail_term = tail(xk) if tail is not None else ca.MX(0)
        nlp = {
            "x": ca.vertcat(*w),
            "f": running + tail_term,
            "g": ca.vertcat(*g),
            "p": ca.vertcat(x0, pp),
        }
        self._solver = ca.nlpsol(
            "best_response",
            "ipopt",
            nlp,
            {
                "ipopt.print_level": 0,
                "print_time": False,
                "ipopt.tol": s.tolerance,
                "ipopt.max_iter": s.max_iterations,
                "ipopt.sb": "yes",
                # MUMPS's own scaling fails on larger grids with a moving leader (a memory
                # reallocation, then "Problem in step computation"); IPOPT scales the NLP
                # itself, and unscaled MUMPS solves every problem in the tests
                "ipopt.mumps_scaling": 0,
            },
        )
        self._parts = ca.Function(
            "parts",
            [nlp["x"], x0, pp],
            [running, tail_term, ca.horzcat(*xs_start), ca.horzcat(*us)],
        )
        self._final_cost = ca.Function(
            "final", [x_sym, u_sym, p_sym], [ocp.running_cost(agent, x_sym, u_sym, inputs)]
        )
        self._lbg, self._ubg = lbg, ubg
        self._n_w = nlp["x"].shape[0]
        self._guess = self._closed_loop(policies, tau, x_sym, p_sym)
        self._nx, self._nu = nx, nu
        self._warm: Any = None

    def solve(
        self, x0: ArrayLike, *, warm_start: bool = True, parameters: ArrayLike | None = None
    ) -> BestResponseResult:
        """Solve from the stacked initial state ``x0``; warm-started from the last solution.

        ``parameters`` are the values of P for policies built with ``policy_parameters``."""
        x0v = np.asarray(x0, dtype=np.float64).ravel()
        if x0v.size != self._nx or not np.all(np.isfinite(x0v)):
            raise DimensionError(f"x0: expected {self._nx} finite numbers, got {x0v.size}")
        pv = np.zeros(0) if parameters is None else np.asarray(parameters, float).ravel()
        if pv.size != self._n_p:
            raise DimensionError(f"parameters: expected {self._n_p} numbers, got {pv.size}")
        guess = self._warm if (warm_start and self._warm is not None) else self._initial(x0v, pv)
        sol = self._solver(x0=guess, p=np.concatenate([x0v, pv]), lbg=self._lbg, ubg=self._ubg)
        stats = self._solver.stats()
        status = str(stats.get("return_status", "unknown"))
        raise_if_interrupted(status)  # an interrupted solve is never a result
        success = status == "Solve_Succeeded"
        w = np.asarray(sol["x"]).ravel()
        parts = self._parts(w, x0v, pv)
        running, tail = float(parts[0]), float(parts[1])
        xs, us = (np.asarray(v, dtype=np.float64) for v in parts[2:])
        t = np.linspace(0.0, self.settings.horizon, self.settings.intervals + 1)
        if success:
            self._warm = w
        final = float(self._final_cost(xs[:, -1], us[:, -1], pv))
        total = running + tail if success else float("nan")
        return BestResponseResult(
            status=status,
            success=success,
            message=(
                f"agent {self.agent}: IPOPT {status} after {stats.get('iter_count', 0)} iterations"
            ),
            cost=total,
            running_cost=running if success else float("nan"),
            tail_value=tail if success else float("nan"),
            final_running_cost=final,
            iterations=int(stats.get("iter_count", 0)),
            t=t,
            x=xs.T,
            u=us.T,
        )

    def _closed_loop(
        self, policies: Sequence[ca.Function], tau: Sequence[float], x: ca.SX, p: ca.SX
    ) -> Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]:
        """``(X0, P) -> (X, u_i)`` at every grid point of the NLP (interval starts and
        collocation points) along the closed loop of the given joint policy (CVODES)."""
        s = self.settings
        own = [(q(x, p) if self._n_p else q(x)) for q in policies]
        h = s.horizon / s.intervals
        times = [k * h + t * h for k in range(s.intervals) for t in tau] + [s.horizon]
        flow = ca.integrator(
            "guess",
            "cvodes",
            {"x": x, "p": p, "ode": self.ocp.dynamics(x, own)},
            0.0,
            times[1:],
            {
                "abstol": 1e-9,
                "reltol": 1e-7,
                "show_eval_warnings": False,
                "disable_internal_warnings": True,
            },
        )
        u_own = ca.Function("u_own", [x, p], [own[self.agent]]).map(len(times))

        def closed_loop(x0: FloatArray, parameters: FloatArray) -> tuple[FloatArray, FloatArray]:
            # the integrator called directly: inside an MX Function a failure would print its
            # inputs to the terminal before raising
            path = np.column_stack([x0, np.asarray(flow(x0=x0, p=parameters)["xf"])])
            return path, np.asarray(u_own(path, parameters))

        return closed_loop

    def _initial(self, x0: FloatArray, parameters: FloatArray) -> FloatArray:
        """The start of IPOPT: the closed loop of the policy the best response answers (every
        state and input variable on its trajectory), or - when that cannot be integrated -
        every state at x0 and every input at 0."""
        s = self.settings
        try:
            path, u = (np.asarray(v, dtype=np.float64) for v in self._guess(x0, parameters))
        except RuntimeError:
            path = np.empty((x0.size, 0))
        if path.shape[1] != s.intervals * (s.degree + 1) + 1 or not np.all(np.isfinite(path)):
            per_interval = [np.zeros(self._nu), x0] * s.degree + [x0]
            return np.concatenate([x0, *[np.concatenate(per_interval)] * s.intervals])
        parts = [path[:, 0]]
        for k in range(s.intervals):
            base = k * (s.degree + 1)
            for j in range(1, s.degree + 1):
                parts += [u[:, base + j], path[:, base + j]]
            parts.append(path[:, base + s.degree + 1])
        return np.concatenate(parts)


def _coefficients(tau: Sequence[float]) -> tuple[list[list[float]], list[float], list[float]]:
    """Lagrange collocation coefficients on ``tau = [0, tau_1, ..., tau_d]``.

    ``C[r][j] = dL_r/dtau(tau_j)`` and ``D[r] = L_r(1)`` for the polynomial through all d + 1
    points; ``B[j]`` are the weights of the interpolatory quadrature on the collocation points
    ``tau_1..tau_d`` alone (``B[0] = 0``): exact for degree 2d - 1 (Legendre) and 2d - 2
    (Radau).  (Integrating the (d + 1)-point interpolant and dropping its ``tau_0`` weight is
    the same rule only when that weight vanishes, which fails for Radau with d = 1.)
    """
    d = len(tau) - 1
    c_mat = [[0.0] * (d + 1) for _ in range(d + 1)]
    d_vec, b_vec = [0.0] * (d + 1), [0.0] * (d + 1)
    for r in range(d + 1):
        poly = _lagrange(tau, r)
        d_vec[r] = float(poly(1.0))
        deriv = np.polyder(poly)
        for j in range(d + 1):
            c_mat[r][j] = float(deriv(tau[j]))
        if r >= 1:
            b_vec[r] = float(np.polyint(_lagrange(tau[1:], r - 1))(1.0))
    return c_mat, d_vec, b_vec


def _lagrange(nodes: Sequence[float], r: int) -> np.poly1d:
    """The Lagrange basis polynomial of ``nodes[r]``."""
    poly = np.poly1d([1.0])
    for k, node in enumerate(nodes):
        if k != r:
            poly *= np.poly1d([1.0, -node]) / (nodes[r] - node)
    return poly
