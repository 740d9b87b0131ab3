"""Off-policy, model-free policy iteration from one recorded batch, against independent answers:
python-control's `care` for one agent, the coupled-Riccati Nash equilibrium of
optcoord.optimal.oracles.lq_oracles for a network, and the loss of excitation when the record does
not explore.  The records are made here by scipy's solve_ivp from the true (A, B), which the
learner never sees."""

import control
import numpy as np
import pytest
import sympy
from scipy.integrate import solve_ivp

from optcoord.io.records import Record
from optcoord.model.agents import AgentModel
from optcoord.optimal.bases import make_basis
from optcoord.optimal.from_data.off_policy import OffPolicySettings, off_policy_iteration
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.oracles.lq_oracles import LQNetwork, nash_equilibrium


def record_of(a_joint, b_blocks, k0, x0, *, amplitude=0.5, horizon=10.0, dt=1e-3, seed=0):
    """Samples of X' = A X + sum_i B_i u_i under u_i = -K0_i X + e_i(t), e_i a sum of twelve
    sinusoids (seeded), by DOP853 at tolerance 1e-12."""
    rng = np.random.default_rng(seed)
    freq = rng.uniform(0.5, 20.0, (len(b_blocks), 12))
    phase = rng.uniform(0.0, 2 * np.pi, (len(b_blocks), 12))

    def inputs(t, x):
        noise = amplitude * np.sin(freq * t + phase).sum(axis=1)
        return np.array([-(k0[i] @ x)[0] + noise[i] for i in range(len(b_blocks))])

    def rhs(t, x):
        u = inputs(t, x)
        return a_joint @ x + sum(b[:, 0] * u[i] for i, b in enumerate(b_blocks))

    t = np.arange(0.0, horizon + dt / 2, dt)
    sol = solve_ivp(rhs, (0.0, t[-1]), x0, t_eval=t, rtol=1e-12, atol=1e-12, method="DOP853")
    u = np.array([inputs(ti, xi) for ti, xi in zip(t, sol.y.T, strict=True)])
    n = a_joint.shape[0] // len(b_blocks)
    return Record.from_arrays(t, sol.y.T.reshape(t.size, -1, n), u[:, :, None])


def linear_policy(k):
    return lambda states: -states @ np.atleast_2d(k).T


A = np.array([[0.0, 1.0], [1.0, -1.0]])  # unstable
B = np.array([[0.0], [1.0]])
K0 = np.array([[3.0, 2.0]])  # A - B K0 is Hurwitz


def one_agent_problem():
    ocp = NetworkOCP.build(
        [AgentModel.linear(A, B)], [[1]], q=1.0, r=1.0, pinning=[1.0], leader=[0.0, 0.0]
    )
    return ocp, make_basis("quadratic", 0, [], 2, pinned=1.0)


@pytest.mark.parametrize(("rule", "tolerance"), [("simpson", 1e-8), ("trapezoid", 1e-4)])
def test_one_agent_learns_the_riccati_solution(rule, tolerance):
    rec = record_of(A, [B], [K0], [1.0, -1.0])
    ocp, basis = one_agent_problem()
    result = off_policy_iteration(
        rec, ocp, [basis], [linear_policy(K0)], OffPolicySettings(quadrature=rule)
    )
    assert result.success, result.message
    p = control.care(A, B, np.eye(2), np.eye(1))[0]
    # V = theta . (x0^2, x0 x1, x1^2) = x^T P x
    np.testing.assert_allclose(result.theta[0], [p[0, 0], 2 * p[0, 1], p[1, 1]], atol=tolerance)
    # the learned policy is the LQR gain: mu = -1/2 R^-1 W psi with psi = (x0, x1)
    gain = 0.5 * result.policy_weights[0]
    np.testing.assert_allclose(gain, B.T @ p, atol=10 * tolerance)
    diag = result.history[-1]["agents"][0]
    assert diag["rank"] == diag["unknowns"] == 5 and diag["informative_share"] == 1.0


@pytest.mark.parametrize(("rule", "ratio"), [("trapezoid", 4.0), ("simpson", 16.0)])
def test_the_error_falls_with_the_order_of_the_quadrature(rule, ratio):
    """Halving the step divides the error of the learned value by about 4 (trapezoid, O(h^2))
    or 16 (Simpson, O(h^4)): the integrals of the record dominate the error."""
    ocp, basis = one_agent_problem()
    p = control.care(A, B, np.eye(2), np.eye(1))[0]
    want = [p[0, 0], 2 * p[0, 1], p[1, 1]]
    settings = OffPolicySettings(quadrature=rule, epsilon=1e-24, max_iterations=60)
    errors = []
    for dt in (4e-3, 2e-3, 1e-3):
        rec = record_of(A, [B], [K0], [1.0, -1.0], dt=dt)
        result = off_policy_iteration(rec, ocp, [basis], [linear_policy(K0)], settings)
        errors.append(np.abs(result.theta[0] - want).max())
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(np.abs(ratios / ratio - 1) < 0.1), ratios


def test_three_agents_learn_the_nash_equilibrium():
    """Three scalar agents x_i' = 0.2 x_i + b_i u_i on a complete graph, leaderless: the
    learned values equal the coupled-Riccati Nash solution (on the disagreement space)."""
    b = [1.0, 0.5, 2.0]
    s = np.ones((3, 3))
    net = LQNetwork.build([[[0.2]]] * 3, [[[v]] for v in b], s, q=1.0, r=1.0)
    k0 = []
    for i in range(3):
        row = np.zeros((1, 3))
        row[0, i] = 2.0 / b[i]
        for j in range(3):
            if j != i:
                row[0, j] -= 1.0 / b[i]
        k0.append(row)
    nash = nash_equilibrium(net, k0)
    assert nash.success, nash.message
    blocks = [np.eye(3)[:, [i]] * b[i] for i in range(3)]
    rec = record_of(0.2 * np.eye(3), blocks, k0, [1.0, -0.5, 0.2], amplitude=0.3, horizon=8.0)
    agents = [AgentModel.linear([[0.2]], [[v]]) for v in b]
    ocp = NetworkOCP.build(agents, s, q=1.0, r=1.0)
    bases = [make_basis("quadratic", i, [j for j in range(3) if j != i], 1) for i in range(3)]
    settings = OffPolicySettings(quadrature="simpson", epsilon=1e-20, max_iterations=60)
    result = off_policy_iteration(rec, ocp, bases, [linear_policy(k) for k in k0], settings)
    assert result.success, result.message
    rng = np.random.default_rng(1)
    points = rng.normal(size=(20, 3))
    for i, basis in enumerate(bases):
        order = [a for _, a, _ in basis.variables]  # the basis's own agent comes first
        phi = sympy.lambdify(basis.symbols(), list(basis.expressions), "numpy")
        learned = np.array([np.dot(phi(*x[order]), result.theta[i]) for x in points])
        oracle = np.einsum("pi,ij,pj->p", points, nash.values[i], points)
        np.testing.assert_allclose(learned, oracle, rtol=1e-6, atol=1e-8)
        # and the policy: mu_i = -1/2 W_ii psi_i, psi_i the states in the basis's order
        gain = np.zeros(3)
        gain[order] = 0.5 * result.policy_weights[i][0] / 1.0  # R_i = 1
        np.testing.assert_allclose(gain, nash.gains[i][0], atol=1e-6)


def test_three_agents_learn_the_nash_equilibrium_from_a_noisy_record():
    """The same network recorded 8 s every 2 ms, states measured with noise 1e-2 (RMS 0.66):
    every agent's value (over its neighbours' states too) is within 3% of the coupled-Riccati
    Nash value and within the error bound; plain least squares on the same intervals is 30% off."""
    b = [1.0, 0.5, 2.0]
    s = np.ones((3, 3))
    net = LQNetwork.build([[[0.2]]] * 3, [[[v]] for v in b], s, q=1.0, r=1.0)
    k0 = [(2.0 * np.eye(3)[[i]] - (np.ones((1, 3)) - np.eye(3)[[i]])) / b[i] for i in range(3)]
    nash = nash_equilibrium(net, k0)
    blocks = [np.eye(3)[:, [i]] * b[i] for i in range(3)]
    rec = record_of(
        0.2 * np.eye(3), blocks, k0, [1.0, -0.5, 0.2], amplitude=0.3, horizon=8.0, dt=2e-3
    )
    noisy = Record.from_arrays(
        rec.t, rec.x + 1e-2 * np.random.default_rng(2).standard_normal(rec.x.shape), rec.u
    )
    agents = [AgentModel.linear([[0.2]], [[v]]) for v in b]
    ocp = NetworkOCP.build(agents, s, q=1.0, r=1.0)
    bases = [make_basis("quadratic", i, [j for j in range(3) if j != i], 1) for i in range(3)]
    points = np.random.default_rng(1).normal(size=(20, 3))
    errors = []
    for noise in (1e-2, 0.0):
        settings = OffPolicySettings(max_iterations=60, state_noise=noise, samples_per_interval=200)
        result = off_policy_iteration(noisy, ocp, bases, [linear_policy(k) for k in k0], settings)
        worst = 0.0
        for i, basis in enumerate(bases):
            order = [a for _, a, _ in basis.variables]
            phi = sympy.lambdify(basis.symbols(), list(basis.expressions), "numpy")
            learned = np.array([np.dot(phi(*x[order]), result.theta[i]) for x in points])
            oracle = np.einsum("pi,ij,pj->p", points, nash.values[i], points)
            worst = max(worst, float(np.abs(learned - oracle).max() / np.abs(oracle).max()))
        errors.append((worst, result.error_estimate, result.status))
    (new, bound, status), (plain, _, _) = errors
    assert new < 3e-2 and new <= bound and status == "evaluation_inaccurate", errors
    assert plain > 0.2, errors


def test_a_record_without_exploration_loses_excitation():
    """Recorded under the target policy itself (no probing), u - mu = 0: the policy weights
    are not identifiable, which is excitation_lost with the rank, never converged."""
    rec = record_of(A, [B], [K0], [1.0, -1.0], amplitude=0.0, horizon=3.0)
    ocp, basis = one_agent_problem()
    result = off_policy_iteration(rec, ocp, [basis], [linear_policy(K0)])
    assert result.status == "excitation_lost" and not result.success
    diag = result.history[-1]["agents"][0]
    assert diag["unknowns"] == 5 and diag["rank"] < 5
    assert f"agent 0: rank {diag['rank']} of 5 unknowns" in result.message


def converse_record():
    """8 s of the converse-HJB agent under u = -3 x2 + probe, by solve_ivp at 1e-12."""

    def g(x):
        return np.cos(2 * x[0]) + 2

    def rhs(t, x, noise):
        u = -3.0 * x[1] + noise(t)
        return [-x[0] + x[1], -0.5 * x[0] - 0.5 * x[1] * (1 - g(x) ** 2) + g(x) * u]

    rng = np.random.default_rng(4)
    freq, phase = rng.uniform(0.5, 15.0, 10), rng.uniform(0, 2 * np.pi, 10)

    def noise(t):
        return 0.4 * np.sin(freq * t + phase).sum()

    t = np.arange(0.0, 8.0 + 5e-4, 1e-3)
    sol = solve_ivp(rhs, (0, t[-1]), [0.8, -0.6], t_eval=t, args=(noise,), rtol=1e-12, atol=1e-12)
    u = np.array([-3.0 * x[1] + noise(s) for s, x in zip(t, sol.y.T, strict=True)])
    return Record.from_arrays(t, sol.y.T[:, None, :], u[:, None, None])


def test_the_converse_hjb_agent_learns_its_known_value_from_data():
    """Nevistic-Primbs: x1' = -x1 + x2, x2' = -x1/2 - x2 (1 - (cos 2x1 + 2)^2)/2 + (cos 2x1 + 2) u,
    Q = I, R = 1: V* = x1^2/2 + x2^2.  With g depending on x1, psi needs the multiplier
    cos(2 x1); the learned weights are (0.5, 0, 1) and the policy -(cos 2x1 + 2) x2."""

    rec = converse_record()
    agent = AgentModel.unknown(["x1", "x2"], ["u"])
    ocp = NetworkOCP.build([agent], [[1]], q=1.0, r=1.0, pinning=[1.0], leader=[0.0, 0.0])
    basis = make_basis("quadratic", 0, [], 2, pinned=1.0)
    x1 = sympy.Symbol("x0_0", real=True)
    settings = OffPolicySettings(quadrature="simpson")
    result = off_policy_iteration(
        rec, ocp, [basis], [lambda s: -3.0 * s[:, [1]]], settings, multipliers=[[sympy.cos(2 * x1)]]
    )
    assert result.success, result.message
    np.testing.assert_allclose(result.theta[0], [0.5, 0.0, 1.0], atol=1e-6)
    features = [str(f) for f in result.features[0]]
    weights = dict(zip(features, -0.5 * result.policy_weights[0][0], strict=True))
    want = {"x0_0": 0.0, "x0_1": -2.0, "x0_0*cos(2*x0_0)": 0.0, "x0_1*cos(2*x0_0)": -1.0}
    assert set(weights) == set(want)
    for name, value in want.items():
        assert weights[name] == pytest.approx(value, abs=1e-5)


def test_a_multiplier_outside_the_basis_is_refused():
    ocp, basis = one_agent_problem()
    rec = record_of(A, [B], [K0], [1.0, -1.0], horizon=1.0)
    stray = [[sympy.Symbol("y", real=True)]]
    with pytest.raises(ValueError, match="multipliers: y is not a state of agent 0"):
        off_policy_iteration(rec, ocp, [basis], [linear_policy(K0)], multipliers=stray)


def coupled_riccati_nash(a, blocks, weights, r, k0, sweeps=200):
    """Full-information Nash of the LQ game by Gauss-Seidel best responses, each a care of
    python-control: the oracle, written here."""
    gains = [np.atleast_2d(k).astype(float) for k in k0]
    for _ in range(sweeps):
        change = 0.0
        for i, b in enumerate(blocks):
            a_others = a - sum(blocks[j] @ gains[j] for j in range(len(blocks)) if j != i)
            p = control.care(a_others, b, weights[i], r * np.eye(b.shape[1]))[0]
            new = b.T @ p / r
            change = max(change, float(np.abs(new - gains[i]).max()))
            gains[i] = new
        if change < 1e-14:
            break
    values = []
    for i, b in enumerate(blocks):
        a_others = a - sum(blocks[j] @ gains[j] for j in range(len(blocks)) if j != i)
        values.append(control.care(a_others, b, weights[i], r * np.eye(b.shape[1]))[0])
    return gains, values


def test_leader_following_heterogeneous_agents_learn_the_nash_equilibrium():
    """Two scalar agents x_i' = a_i x_i + b_i u_i (a = 0.3, -0.2; b = 1, 2), each listening to
    the other and pinned to a leader at 0 (b_10 = 1, b_20 = 0.5): the learned values and
    gains equal the full-information Nash equilibrium of coupled Riccati equations."""
    a, b, pin = np.diag([0.3, -0.2]), [1.0, 2.0], [1.0, 0.5]
    blocks = [np.eye(2)[:, [i]] * b[i] for i in range(2)]
    diff = np.array([1.0, -1.0])
    weights = [
        np.outer(diff, diff) + pin[i] * np.outer(np.eye(2)[i], np.eye(2)[i]) for i in range(2)
    ]
    k0 = [np.array([[2.0, 0.0]]), np.array([[0.0, 1.0]])]
    gains, values = coupled_riccati_nash(a, blocks, weights, 1.0, k0)
    rec = record_of(a, blocks, k0, [1.0, -0.8], amplitude=0.4, horizon=8.0)
    agents = [AgentModel.unknown(["x"], ["u"]) for _ in range(2)]
    ocp = NetworkOCP.build(agents, np.ones((2, 2)), q=1.0, r=1.0, pinning=pin, leader=[0.0])
    bases = [make_basis("quadratic", i, [1 - i], 1, pinned=pin[i]) for i in range(2)]
    settings = OffPolicySettings(quadrature="simpson", epsilon=1e-20, max_iterations=60)
    result = off_policy_iteration(rec, ocp, bases, [linear_policy(k) for k in k0], settings)
    assert result.success, result.message
    points = np.random.default_rng(2).normal(size=(20, 2))
    for i, basis in enumerate(bases):
        order = [v for _, v, _ in basis.variables if v >= 0]
        own = [s for s, (_, v, _) in zip(basis.symbols(), basis.variables, strict=True) if v >= 0]
        leader = {
            s: 0.0 for s, (_, v, _) in zip(basis.symbols(), basis.variables, strict=True) if v < 0
        }
        phi = sympy.lambdify(own, [e.subs(leader) for e in basis.expressions], "numpy")
        learned = np.array([np.dot(phi(*x[order]), result.theta[i]) for x in points])
        oracle = np.einsum("pi,ij,pj->p", points, values[i], points)
        np.testing.assert_allclose(learned, oracle, rtol=1e-6, atol=1e-9)
        gain = np.zeros(2)
        gain[order] = 0.5 * result.policy_weights[i][0]
        np.testing.assert_allclose(gain, gains[i][0], atol=1e-6)


def test_the_published_diesel_engine_example_learns_the_riccati_gain():
    """Jiang & Jiang (Automatica 2012), Sec. 5: the turbocharged diesel engine with exhaust
    gas recirculation (six states, two inputs; A, B, Q = diag(1, 1, .1, .1, .1, .1), R = I as
    in the paper), K0 = 0 (A is Hurwitz), probing by a hundred sinusoids up to 500 rad/s, two
    seconds of data in intervals of 0.01 s.  The learned gain equals python-control's LQR gain
    within 1e-3 relative.  The regression's condition number is about 4e10 (the engine's
    states differ in scale by orders of magnitude), so the rank test needs a tolerance of
    1e-14 here; with the default 1e-10 the run reports excitation_lost, as it should."""
    a = np.array(
        [
            [-0.4125, -0.0248, 0.0741, 0.0089, 0, 0],
            [101.5873, -7.2651, 2.7608, 2.8068, 0, 0],
            [0.0704, 0.0085, -0.0741, -0.0089, 0, 0.0200],
            [0.0878, 0.2672, 0, -0.3674, 0.0044, 0.3962],
            [-1.8414, 0.0990, 0, 0, -0.0343, -0.0330],
            [0, 0, 0, -359, 187.5364, -87.0316],
        ]
    )
    b = np.array(
        [[-0.0042, 0.0064], [-1.0360, 1.5849], [0.0042, 0], [0.1261, 0], [0, -0.0168], [0, 0]]
    )
    q, r = np.diag([1, 1, 0.1, 0.1, 0.1, 0.1]), np.eye(2)
    rng = np.random.default_rng(0)
    freq, phase = rng.uniform(-500, 500, (2, 100)), rng.uniform(0, 2 * np.pi, (2, 100))

    def probe(t):
        return 0.5 * np.sin(freq * t + phase).sum(axis=1)

    t = np.arange(0.0, 2.0 + 5e-5, 1e-4)
    sol = solve_ivp(
        lambda s, x: a @ x + b @ probe(s),
        (0, t[-1]),
        [10, 2, 10, 2, -1, -2],
        t_eval=t,
        rtol=1e-11,
        atol=1e-11,
        method="Radau",
    )
    u = np.array([probe(s) for s in t])
    rec = Record.from_arrays(t, sol.y.T[:, None, :], u[:, None, :])
    agent = AgentModel.unknown([f"x{k}" for k in range(6)], ["u0", "u1"])
    ocp = NetworkOCP.build([agent], [[1]], q=q, r=r, pinning=[1.0], leader=np.zeros(6), q_leader=q)
    basis = make_basis("quadratic", 0, [], 6, pinned=1.0)
    start = [lambda states: np.zeros((states.shape[0], 2))]
    strict = off_policy_iteration(
        rec, ocp, [basis], start, OffPolicySettings(quadrature="simpson", samples_per_interval=100)
    )
    assert strict.status == "excitation_lost"
    settings = OffPolicySettings(
        quadrature="simpson",
        samples_per_interval=100,
        rank_tolerance=1e-14,
        evaluation_tolerance=1e-2,
    )
    result = off_policy_iteration(rec, ocp, [basis], start, settings)
    assert result.success, result.message
    p, _, k = control.care(a, b, q, r)
    # the jackknife's bound holds the value's true relative error (6.6e-4; the bound 2.1e-3)
    rows, cols = np.triu_indices(6)
    truth = np.where(rows == cols, 1.0, 2.0) * p[rows, cols]
    error = np.abs(result.theta[0] - truth).max() / np.abs(truth).max()
    assert error <= result.error_estimate <= 1e-2
    gain = 0.5 * result.policy_weights[0]  # psi = (x0, ..., x5) in order
    assert np.abs(gain - k).max() / np.abs(k).max() < 1e-3


def test_a_noisy_record_of_the_converse_hjb_agent_is_learned_within_its_bound():
    """The nonlinear agent with 1e-3 noise on its states (RMS 0.19 and 0.29): the default
    estimator smooths and corrects (its bias for a nonlinear agent is the cubic fit's) to 4e-4,
    within its error bound; plain least squares on the same record is 4e-2 off."""
    rec = converse_record()
    noisy = Record.from_arrays(
        rec.t, rec.x + 1e-3 * np.random.default_rng(0).standard_normal(rec.x.shape), rec.u
    )
    agent = AgentModel.unknown(["x1", "x2"], ["u"])
    ocp = NetworkOCP.build([agent], [[1]], q=1.0, r=1.0, pinning=[1.0], leader=[0.0, 0.0])
    basis = make_basis("quadratic", 0, [], 2, pinned=1.0)
    extra = [[sympy.cos(2 * sympy.Symbol("x0_0", real=True))]]
    errors, bounds = [], []
    for noise in (None, 0.0):
        result = off_policy_iteration(
            noisy,
            ocp,
            [basis],
            [lambda s: -3.0 * s[:, [1]]],
            OffPolicySettings(state_noise=noise),
            multipliers=extra,
        )
        errors.append(float(np.abs(result.theta[0] - [0.5, 0.0, 1.0]).max()))
        bounds.append(result.error_estimate)
    assert result.noise["noisy"] is False  # state_noise=0: the plain estimator
    assert errors[0] < 2e-3 and errors[0] <= bounds[0] and errors[1] > 2e-2, (errors, bounds)
