"""The closed loop of a joint value-based policy: states, controls and running costs over time.

With value weights theta_i on bases Phi_i, agent i's policy is the minimiser
``u_i = -1/2 R_i^{-1} G_i(X)^T dPhi_i/dX theta_i`` (report (30)); the network then follows
``X' = f(X) + sum_i G_i(X) u_i``, integrated here by CasADi's CVODES.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from optcoord.optimal.bases import Basis
from optcoord.optimal.ocp import OptimalControlProblem
from optcoord.optimal.residuals import Residuals

__all__ = ["closed_loop"]


def closed_loop(
    ocp: OptimalControlProblem,
    bases: Sequence[Basis],
    theta: Sequence[ArrayLike],
    x0: ArrayLike,
    *,
    horizon: float = 5.0,
    points: int = 201,
) -> dict[str, np.ndarray]:
    """The closed loop of the policies of weights ``theta`` on ``bases`` from the network state
    ``x0``, sampled at ``points`` instants of [0, ``horizon``] (CVODES, relative tolerance
    1e-10, absolute 1e-12).

    Returns
    -------
    dict
        ``t`` (points,), ``x`` (points, state size), ``u`` (points, sum m_i) and ``cost``
        (points, N): each agent's running cost.
    """
    res = Residuals(ocp, bases)
    x = res.x
    inputs = [res.minimizer(i)(x, ca.DM(np.asarray(theta[i]))) for i in range(ocp.n_agents)]
    grid = np.linspace(0.0, horizon, points)
    flow = ca.integrator(
        "closed_loop",
        "cvodes",
        {"x": x, "ode": ocp.dynamics(x, inputs)},
        0.0,
        grid[1:],
        {"abstol": 1e-12, "reltol": 1e-10},
    )
    start = np.asarray(x0, dtype=np.float64).ravel()
    states = np.column_stack([start, np.asarray(flow(x0=start)["xf"])]).T
    u_fun = ca.Function("u", [x], [ca.vertcat(*inputs)])
    r_fun = ca.Function(
        "r",
        [x],
        [ca.vertcat(*[ocp.running_cost(i, x, inputs[i], inputs) for i in range(ocp.n_agents)])],
    )
    controls = np.asarray(u_fun.map(points)(states.T)).T
    costs = np.asarray(r_fun.map(points)(states.T)).T
    return {"t": grid, "x": states, "u": controls, "cost": costs}
