"""Batch Q-policy iteration from logged transitions, against python-control's `dare`: one
agent (the discounted DARE) and a two-agent game (its feedback Nash equilibrium by coupled
DAREs, written here)."""

import control
import numpy as np
import pytest

from optcoord.errors import DimensionError
from optcoord.model.agents import AgentModel
from optcoord.model.records import Record
from optcoord.optimal.from_data.q_from_record import q_iteration_from_record
from optcoord.optimal.network_ocp import NetworkOCP

GAMMA = 0.95


def log(a, blocks, k0, *, episodes=4, steps=60, noise=0.5, seed=0):
    """Transitions X+ = A X + sum_i B_i u_i under u = -K0 X + noise (Gaussian, seeded)."""
    rng = np.random.default_rng(seed)
    b = np.hstack(blocks)
    xs, us, ep = [], [], []
    for e in range(episodes):
        x = rng.uniform(-1, 1, a.shape[0])
        for _ in range(steps):
            u = -k0 @ x + noise * rng.standard_normal(b.shape[1])
            xs.append(x)
            us.append(u)
            ep.append(e)
            x = a @ x + b @ u
    n_agents = len(blocks)
    t = np.concatenate([np.arange(steps, dtype=float)] * episodes)
    return Record.from_arrays(
        t,
        np.array(xs).reshape(-1, n_agents, a.shape[0] // n_agents),
        np.array(us).reshape(-1, n_agents, 1),
        episode=np.array(ep),
    )


def discounted_best_response(a_i, b_i, m_i, r_i):
    p = control.dare(np.sqrt(GAMMA) * a_i, np.sqrt(GAMMA) * b_i, m_i, r_i)[0]
    k = GAMMA * np.linalg.solve(r_i + GAMMA * b_i.T @ p @ b_i, b_i.T @ p @ a_i)
    return p, k


def test_one_agent_learns_the_discounted_dare_gain():
    a, b = np.array([[1.0, 0.1], [0.0, 1.02]]), np.array([[0.0], [0.1]])
    agent = AgentModel.unknown(["p", "v"], ["u"])
    ocp = NetworkOCP.build([agent], [[1]], q=1.0, r=0.5, pinning=[1.0], leader=[0.0, 0.0])
    k0 = np.array([[2.0, 3.0]])
    result = q_iteration_from_record(log(a, [b], k0), ocp, k0, gamma=GAMMA)
    assert result.success, result.message
    _, k = discounted_best_response(a, b, np.eye(2), 0.5 * np.eye(1))
    np.testing.assert_allclose(result.gain, k, rtol=1e-8)


def test_two_agents_learn_the_feedback_nash_equilibrium():
    """x_i+ = a_i x_i + b_i u_i, each listening to the other and pinned to the origin: the
    joint greedy policy of the learned Q-functions is the Nash equilibrium of the coupled
    discounted DAREs."""
    a = np.diag([1.05, 0.9])
    blocks = [np.array([[1.0], [0.0]]) * 0.5, np.array([[0.0], [1.0]]) * 0.8]
    agents = [AgentModel.unknown(["x"], ["u"]) for _ in range(2)]
    pin = [1.0, 0.5]
    ocp = NetworkOCP.build(agents, np.ones((2, 2)), q=1.0, r=1.0, pinning=pin, leader=[0.0])
    diff = np.array([1.0, -1.0])
    weights = [np.outer(diff, diff) + pin[i] * np.diag(np.eye(2)[i]) for i in range(2)]
    gains = [np.array([[1.0, 0.0]]), np.array([[0.0, 0.5]])]
    for _ in range(500):  # Gauss-Seidel best responses: the oracle
        for i in range(2):
            a_i = a - blocks[1 - i] @ gains[1 - i]
            gains[i] = discounted_best_response(a_i, blocks[i], weights[i], np.eye(1))[1]
    k0 = np.vstack([np.array([[1.0, 0.0]]), np.array([[0.0, 0.5]])])
    result = q_iteration_from_record(log(a, blocks, k0, episodes=6), ocp, k0, gamma=GAMMA)
    assert result.success, result.message
    np.testing.assert_allclose(result.gain, np.vstack(gains), rtol=1e-7, atol=1e-10)


def test_logs_without_exploration_lose_excitation_and_a_moved_leader_is_refused():
    a, b = np.array([[1.0, 0.1], [0.0, 1.02]]), np.array([[0.0], [0.1]])
    agent = AgentModel.unknown(["p", "v"], ["u"])
    ocp = NetworkOCP.build([agent], [[1]], q=1.0, r=0.5, pinning=[1.0], leader=[0.0, 0.0])
    k0 = np.array([[2.0, 3.0]])
    result = q_iteration_from_record(log(a, [b], k0, noise=0.0), ocp, k0, gamma=GAMMA)
    assert result.status == "excitation_lost" and "agent 0" in result.message
    moved = NetworkOCP.build([agent], [[1]], pinning=[1.0], leader=[1.0, 0.0])
    with pytest.raises(DimensionError, match="affine"):
        q_iteration_from_record(log(a, [b], k0), moved, k0, gamma=GAMMA)
