import control
import numpy as np
import pytest

from optcoord.model.agents import AgentModel, preset
from optcoord.optimal.from_data.qlearning import (
    Q_BASES,
    make_q_basis,
    q_policy_iteration,
    td_q_learning,
)
from optcoord.optimal.network_ocp import NetworkOCP

A = np.array([[0.0, 1.0], [-1.0, -0.5]])
B = np.array([[0.0], [1.0]])
T, GAMMA = 0.1, 0.95


def one_agent():
    return NetworkOCP.build([AgentModel.linear(A, B)], [[1]], pinning=[1.0])


def q_matrix(p):
    """The discounted LQ Q-function matrix over [x; u] for the value x^T P x."""
    ad, bd = np.eye(2) + T * A, T * B
    return np.block(
        [
            [np.eye(2) + GAMMA * ad.T @ p @ ad, GAMMA * ad.T @ p @ bd],
            [GAMMA * bd.T @ p @ ad, np.eye(1) + GAMMA * bd.T @ p @ bd],
        ]
    )


def to_theta(h):
    """Coefficients on the quadratic monomials (x0^2, x0 x1, x0 u, x1^2, x1 u, u^2)."""
    return np.array([h[a, b] if a == b else 2 * h[a, b] for a in range(3) for b in range(a, 3)])


def test_batch_q_policy_iteration_matches_the_discounted_dare():
    ad, bd = np.eye(2) + T * A, T * B
    p_star, _, _ = control.dare(np.sqrt(GAMMA) * ad, np.sqrt(GAMMA) * bd, np.eye(2), np.eye(1))
    result = q_policy_iteration(
        one_agent(),
        [make_q_basis("quadratic", one_agent(), 0)],
        [to_theta(q_matrix(5 * np.eye(2)))],
        step=T,
        gamma=GAMMA,
        samples=60,
    )
    assert result.success and result.iterations <= 15
    np.testing.assert_allclose(result.theta[0], to_theta(q_matrix(p_star)), rtol=1e-9, atol=1e-12)


def test_td_rule_41_one_step_by_hand():
    ocp = one_agent()
    basis = [make_q_basis("quadratic", ocp, 0)]
    theta0 = to_theta(q_matrix(2 * np.eye(2)))
    x0 = np.array([0.3, -0.2])
    res, xs, _ = td_q_learning(
        ocp, basis, x0, step=T, steps=1, gamma=GAMMA, alpha=0.1, initial=[theta0]
    )
    # by hand: u(0) = 0, x(1) = x0 + T A x0, u(1) = argmin of the quadratic Q at x(1)
    x1 = x0 + T * A @ x0
    h = q_matrix(2 * np.eye(2))
    u1 = -np.linalg.solve(h[2:, 2:], h[2:, :2] @ x1)

    def phi(x, u):
        z = np.concatenate([x, u])
        return np.array([z[a] * z[b] for a in range(3) for b in range(a, 3)])

    r = x0 @ x0
    expected = theta0 + 0.1 * (r + GAMMA * phi(x1, u1) @ theta0 - phi(x0, [0.0]) @ theta0) * phi(
        x0, [0.0]
    )
    np.testing.assert_allclose(xs[1], x1, rtol=1e-14)
    np.testing.assert_allclose(res.theta[0], expected, rtol=1e-12)


def test_reports_one_parameter_q_function_moves_agents_apart():
    ring = np.array([[1, 1, 0], [0, 1, 1], [1, 0, 1]]).astype(bool) & ~np.eye(3, dtype=bool)
    ocp = NetworkOCP.build([preset("single_integrator")] * 3, ring, q=10.0, r=5.0)
    bases = [make_q_basis("report", ocp, i) for i in range(3)]
    assert bases[0].strings() == ["u0_0**2 + u0_0*(-x0_0 + x1_0) + (-x0_0 + x1_0)**2"]
    res, xs, _ = td_q_learning(
        ocp, bases, np.array([0.5, 0.2, 0.3]), step=0.05, steps=400, gamma=0.98, alpha=0.5
    )
    # its minimiser u_i = -(x_j - x_i)/2 pushes each agent away from its neighbour
    assert res.status == "diverged" or np.ptp(xs[-1]) > 10 * np.ptp(xs[0])


def test_q_basis_names():
    assert set(Q_BASES) == {"report", "quadratic"}
    with pytest.raises(ValueError, match="unknown"):
        make_q_basis("cubic", one_agent(), 0)


def test_non_affine_discrete_model_and_the_q_bellman_function():
    from optcoord.model.agents import DiscreteAgentModel
    from optcoord.optimal.from_data.qlearning import q_bellman_function

    ocp = one_agent()
    # the same Euler step written as a discrete model: Q-PI must give the same answer
    ad, bd = np.eye(2) + T * A, T * B
    model = DiscreteAgentModel.from_strings(
        ["x0", "x1"],
        ["u"],
        [
            f"({float(ad[0, 0])!r})*x0 + ({float(ad[0, 1])!r})*x1 + ({float(bd[0, 0])!r})*u",
            f"({float(ad[1, 0])!r})*x0 + ({float(ad[1, 1])!r})*x1 + ({float(bd[1, 0])!r})*u",
        ],
    )
    basis = [make_q_basis("quadratic", ocp, 0)]
    p_star, _, _ = control.dare(np.sqrt(GAMMA) * ad, np.sqrt(GAMMA) * bd, np.eye(2), np.eye(1))
    result = q_policy_iteration(
        ocp,
        basis,
        [to_theta(q_matrix(5 * np.eye(2)))],
        step=T,
        gamma=GAMMA,
        samples=60,
        discrete=[model],
    )
    np.testing.assert_allclose(result.theta[0], to_theta(q_matrix(p_star)), rtol=1e-9, atol=1e-12)
    # at the optimum the Q-Bellman residual vanishes for the greedy next action
    h = q_matrix(p_star)
    fun = q_bellman_function(ocp, basis, 0, step=T, gamma=GAMMA, discrete=[model])
    rng = np.random.default_rng(3)
    for _ in range(5):
        x, u = rng.normal(size=2), rng.normal(size=1)
        x_next = ad @ x + bd @ u
        u_next = -np.linalg.solve(h[2:, 2:], h[2:, :2] @ x_next)
        assert abs(float(fun(x, u, u_next, to_theta(h)))) < 1e-10
    # a genuinely non-affine step is accepted and run
    bent = DiscreteAgentModel.from_strings(
        ["x0", "x1"], ["u"], ["x0 + 0.1*x1", "x1 + 0.1*tanh(u) - 0.1*x0"]
    )
    res, xs, _ = td_q_learning(
        ocp,
        basis,
        np.array([0.5, 0.0]),
        step=T,
        steps=50,
        gamma=GAMMA,
        alpha=0.01,
        initial=[to_theta(q_matrix(p_star))],
        discrete=[bent],
    )
    assert res.status == "completed" and xs.shape == (51, 2)


def test_td_rule_uses_the_given_discrete_model_not_the_euler_step():
    import scipy.linalg as sla

    from optcoord.model.agents import DiscreteAgentModel

    ocp = one_agent()
    # the exact (zero-order-hold) step differs from the Euler step I + T A by O(T^2)
    big = sla.expm(np.block([[A, B], [np.zeros((1, 3))]]) * T)
    ad, bd = big[:2, :2], big[:2, 2:]
    assert np.abs(ad - (np.eye(2) + T * A)).max() > 1e-3
    rows = [
        " + ".join(
            f"({float(c)!r})*{v}"
            for c, v in zip([*ad[r], bd[r, 0]], ["x0", "x1", "u"], strict=True)
        )
        for r in range(2)
    ]
    model = DiscreteAgentModel.from_strings(["x0", "x1"], ["u"], rows)
    basis = [make_q_basis("quadratic", ocp, 0)]
    h = q_matrix(2 * np.eye(2))
    theta0 = to_theta(h)
    x0 = np.array([0.3, -0.2])
    res, xs, us = td_q_learning(
        ocp, basis, x0, step=T, steps=2, gamma=GAMMA, alpha=0.1, initial=[theta0], discrete=[model]
    )
    # by hand, with the exact step: x1 = Ad x0 (u0 = 0), then x2 = Ad x1 + Bd u1
    x1 = ad @ x0
    np.testing.assert_allclose(xs[1], x1, rtol=1e-14)
    u1 = us[1]
    np.testing.assert_allclose(xs[2], ad @ x1 + bd @ u1, rtol=1e-13)
    euler, _, _ = td_q_learning(
        ocp, basis, x0, step=T, steps=2, gamma=GAMMA, alpha=0.1, initial=[theta0]
    )
    assert np.abs(euler.theta[0] - res.theta[0]).max() > 1e-6  # the model argument matters
