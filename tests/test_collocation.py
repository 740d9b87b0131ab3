import casadi as ca
import numpy as np
import pytest
from conftest import converse

from optcoord.model.agents import preset
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.oracles.collocation import CollocationBestResponse, CollocationSettings
from optcoord.optimal.oracles.lq_oracles import LQNetwork, best_response

RING = np.array([[1, 1, 0], [0, 1, 1], [1, 0, 1]])
LINKS = RING.astype(bool) & ~np.eye(3, dtype=bool)


def ring(model=None):
    return NetworkOCP.build([model or preset("single_integrator")] * 3, LINKS, r=0.25)


def difference_policies(k=1.0):
    x = ca.SX.sym("X", 3)
    return [ca.Function(f"u{i}", [x], [-k * (x[i] - x[(i + 1) % 3])]) for i in range(3)]


@pytest.mark.parametrize("scheme", ["legendre", "radau"])
@pytest.mark.parametrize("agent", [0, 2])
def test_lq_collocation_best_response_equals_riccati(scheme, agent):
    solver = CollocationBestResponse(
        ring(),
        agent,
        difference_policies(),
        settings=CollocationSettings(horizon=30, intervals=300, scheme=scheme),
    )
    net = LQNetwork.build([[[0.0]]] * 3, [[[1.0]]] * 3, RING, q=1.0, r=0.25)
    gains = [
        np.array([[1.0 if c == i else -1.0 if c == (i + 1) % 3 else 0.0 for c in range(3)]])
        for i in range(3)
    ]
    riccati = best_response(net, agent, gains)
    for x0 in ([0.5, 0.2, 0.3], [0.1, -0.4, 0.7]):  # the second solve reuses the NLP
        result = solver.solve(x0)
        want = float(np.asarray(x0) @ riccati.p @ np.asarray(x0))
        assert result.success and result.status == "Solve_Succeeded"
        assert result.cost == pytest.approx(want, rel=1e-5)
        assert result.final_running_cost < 1e-12  # the neglected tail is negligible


def test_converse_hjb_collocation_cost_equals_the_known_value():
    x = ca.SX.sym("X", 2)
    solver = CollocationBestResponse(
        converse(),
        0,
        [ca.Function("u", [x], [0 * x[0]])],
        settings=CollocationSettings(horizon=25, intervals=250),
    )
    iterations = []
    for x0 in ([0.5, -0.3], [0.4, -0.2], [-0.6, 0.8]):
        result = solver.solve(x0)
        assert result.success, result.message
        assert result.cost == pytest.approx(0.5 * x0[0] ** 2 + x0[1] ** 2, rel=1e-5)
        iterations.append(result.iterations)
    cold = solver.solve([0.4, -0.2], warm_start=False)
    assert cold.success and cold.iterations >= iterations[1]


def test_a_failed_ipopt_solve_is_reported_not_a_number():
    x = ca.SX.sym("X", 2)
    solver = CollocationBestResponse(
        converse(),
        0,
        [ca.Function("u", [x], [0 * x[0]])],
        settings=CollocationSettings(horizon=25, intervals=100, max_iterations=1),
    )
    result = solver.solve([1.5, -1.0], warm_start=False)
    assert not result.success and result.status != "Solve_Succeeded"
    assert np.isnan(result.cost) and result.status in result.message


def test_settings_are_validated():
    with pytest.raises(ValueError, match="scheme"):
        CollocationSettings(scheme="chebyshev")
    with pytest.raises(ValueError):
        CollocationSettings(intervals=0)


@pytest.mark.parametrize("scheme", ["legendre", "radau"])
@pytest.mark.parametrize("degree", range(1, 10))
def test_cost_quadrature_is_exact_to_the_schemes_degree(scheme, degree):
    import casadi as ca

    from optcoord.optimal.oracles.collocation import _coefficients

    tau = [0.0, *ca.collocation_points(degree, scheme)]
    _, _, weights = _coefficients(tau)
    assert weights[0] == 0.0  # the cost is sampled at the collocation points only
    exact = 2 * degree - 1 if scheme == "legendre" else 2 * degree - 2
    for k in range(exact + 1):
        rule = sum(w * t**k for w, t in zip(weights, tau, strict=True))
        assert rule == pytest.approx(1.0 / (k + 1), rel=1e-9, abs=1e-12), k
    # and no more: the next degree is not integrated exactly (the rule is what it says)
    k = exact + 1
    assert sum(w * t**k for w, t in zip(weights, tau, strict=True)) != pytest.approx(
        1.0 / (k + 1), rel=1e-12
    )


def test_radau_degree_1_is_a_first_order_scheme_not_half_the_cost():
    # the converse problem: V*(x0) = x1^2/2 + x2^2 (0.215 from x0 = (0.5, -0.3))
    x = ca.SX.sym("X", 2)
    policies = [ca.Function("u", [x], [0 * x[0]])]  # one agent: its own policy is unused
    exact = 0.5 * 0.5**2 + 0.3**2
    costs = []
    for intervals in (200, 400):
        settings = CollocationSettings(horizon=20, intervals=intervals, degree=1, scheme="radau")
        br = CollocationBestResponse(converse(), 0, policies, settings=settings)
        result = br.solve([0.5, -0.3])
        assert result.success
        costs.append(result.cost)
    errors = [abs(c - exact) for c in costs]
    # it was 0.1008 against 0.215: its cost weights summed to 1/2
    assert errors[1] < 0.06 * exact
    assert 1.8 < errors[0] / errors[1] < 2.2  # first order: halving h halves the error
