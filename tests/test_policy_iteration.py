import casadi as ca
import control
import numpy as np
import pytest
import scipy.linalg as sla
import sympy
from conftest import CONVERSE

from optcoord.model.agents import AgentModel, preset
from optcoord.optimal.bases import BASES, make_basis
from optcoord.optimal.model_based.policy_iteration import PI_STATUSES, PISettings, policy_iteration
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.oracles.lq_oracles import LQNetwork, nash_equilibrium
from optcoord.optimal.residuals import Residuals

THETA_STAR = np.array([0.5, 0.0, 1.0])  # on the basis x1^2, x1 x2, x2^2


def single_agent(model, q=None, r=1.0):
    return NetworkOCP.build([model], [[1]], r=r, pinning=[1.0], q_leader=q)


def quadratic_to_matrix(theta, n):
    p, idx = np.zeros((n, n)), 0
    for a in range(n):
        for b in range(a, n):
            p[a, b] = p[b, a] = theta[idx] if a == b else theta[idx] / 2
            idx += 1
    return p


def random_linear(seed, n=None):
    rng = np.random.default_rng(seed)
    n, m = int(n or rng.integers(1, 11)), int(rng.integers(1, 3))
    a, b = rng.normal(size=(n, n)), rng.normal(size=(n, m))
    k0 = b.T @ sla.solve_continuous_are(a, b, 100 * np.eye(n), np.eye(m))  # stabilising
    return a, b, k0


def gain_policy(k):
    return lambda x: -ca.mtimes(ca.DM(k), x)


@pytest.mark.parametrize("seed", range(6))
def test_one_linear_agent_model_based_pi_equals_care(seed):
    a, b, k0 = random_linear(seed)
    n = a.shape[0]
    ocp = single_agent(AgentModel.linear(a, b))
    basis = [make_basis("quadratic", 0, [], n, pinned=1.0)]
    result = policy_iteration(
        ocp, basis, [gain_policy(k0)], settings=PISettings(samples=4 * basis[0].size)
    )
    reference, _, _ = control.care(a, b, np.eye(n), np.eye(b.shape[1]))
    assert result.success and result.iterations <= 15
    np.testing.assert_allclose(
        quadratic_to_matrix(result.theta[0], n),
        reference,
        rtol=1e-9,
        atol=1e-9 * np.abs(reference).max(),
    )


def test_one_linear_agent_data_driven_pi_exact_and_trapezoid():
    a, b, k0 = random_linear(3, n=4)
    n = a.shape[0]
    ocp = single_agent(AgentModel.linear(a, b))
    basis = [make_basis("quadratic", 0, [], n, pinned=1.0)]
    reference, _, _ = control.care(a, b, np.eye(n), np.eye(b.shape[1]))
    exact = policy_iteration(
        ocp,
        basis,
        [gain_policy(k0)],
        settings=PISettings(method="data", samples=3 * basis[0].size, period=0.1, epsilon=1e-10),
    )
    assert exact.success, exact.message  # epsilon above CVODES's 1e-12 noise floor
    np.testing.assert_allclose(
        quadratic_to_matrix(exact.theta[0], n),
        reference,
        rtol=1e-7,
        atol=1e-7 * np.abs(reference).max(),
    )
    errors = []
    for steps in (4, 8, 16):
        approx = policy_iteration(
            ocp,
            basis,
            [gain_policy(k0)],
            settings=PISettings(
                method="data",
                integral="trapezoid",
                steps=steps,
                samples=3 * basis[0].size,
                period=0.1,
                epsilon=1e-10,
            ),
        )
        errors.append(np.abs(quadratic_to_matrix(approx.theta[0], n) - reference).max())
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(3.0 < r < 5.0 for r in ratios), (errors, ratios)  # O(h^2): halving h gives /4


@pytest.mark.parametrize("method", ["model", "data"])
def test_converse_hjb_reaches_the_known_weights(method):
    ocp = single_agent(CONVERSE)
    basis = [make_basis("quadratic", 0, [], 2, pinned=1.0)]
    result = policy_iteration(
        ocp, basis, [lambda x: -3 * x[1]], settings=PISettings(method=method, samples=60)
    )
    assert result.success
    np.testing.assert_allclose(result.theta[0], THETA_STAR, atol=1e-6)
    residuals = Residuals(ocp, basis)
    policy = ca.Function("u", [residuals.x], [residuals.minimizer(0)(residuals.x, result.theta[0])])
    hjb = residuals.hjb_residual(0, [policy]).map(500)
    samples = np.random.default_rng(1).uniform(-1, 1, (2, 500))
    assert np.abs(np.asarray(hjb(samples, np.tile(result.theta[0][:, None], 500)))).max() < 1e-8


def test_non_admissible_start_is_a_status():
    ocp = single_agent(CONVERSE)
    basis = [make_basis("quadratic", 0, [], 2, pinned=1.0)]
    result = policy_iteration(ocp, basis, [lambda x: 0 * x[1]])
    assert result.status == "not_admissible" and not result.success
    assert "real part" in result.message


def test_lost_excitation_names_agent_and_iteration():
    ocp = single_agent(CONVERSE)
    basis = [make_basis("quadratic", 0, [], 2, pinned=1.0)]
    result = policy_iteration(
        ocp, basis, [lambda x: -3 * x[1]], settings=PISettings(method="data", samples=2)
    )
    assert result.status == "excitation_lost" and result.agent == 0
    assert "agent 0, iteration 1" in result.message


RING = np.array([[1, 1, 0], [0, 1, 1], [1, 0, 1]])


def ring_ocp(model=None):
    return NetworkOCP.build([model or preset("single_integrator")] * 3, RING, r=0.25)


def difference_policy(i, k=1.0):
    return lambda x: -k * (x[i] - x[(i + 1) % 3])


def test_full_information_pi_fixed_point_is_the_coupled_riccati_nash():
    ocp = ring_ocp()
    bases = [make_basis("quadratic", i, [j for j in range(3) if j != i], 1) for i in range(3)]
    result = policy_iteration(
        ocp,
        bases,
        [difference_policy(i) for i in range(3)],
        settings=PISettings(samples=80, max_iterations=60, epsilon=1e-20),
    )
    # the full-information basis represents every V_i: convergence is earned
    assert result.status == "converged" and max(result.history[-1].relative_residual) < 1e-12
    residuals = Residuals(ocp, bases)
    gains = []
    for i in range(3):
        u = residuals.minimizer(i)(residuals.x, result.theta[i])
        gains.append(np.asarray(ca.evalf(ca.jacobian(u, residuals.x))).reshape(1, 3))
    net = LQNetwork.build([[[0.0]]] * 3, [[[1.0]]] * 3, RING, q=1.0, r=0.25)
    start = [
        np.array([[1.0 if c == i else -1.0 if c == (i + 1) % 3 else 0.0 for c in range(3)]])
        for i in range(3)
    ]
    nash = nash_equilibrium(net, start)
    assert nash.success
    for got, want in zip(gains, nash.gains, strict=True):
        np.testing.assert_allclose(-got, want, atol=1e-6)


@pytest.mark.parametrize("basis_name", ["report", "quadratic", "polynomial"])
def test_report_ring_and_nonlinear_agents_run_end_to_end(basis_name):
    for agents in (None, "nonlinear"):
        ocp = (
            ring_ocp()
            if agents is None
            else NetworkOCP.build(
                [preset(f"report_nonlinear_{k}") for k in (1, 2, 3)], RING, r=0.25
            )
        )
        bases = [make_basis(basis_name, i, ocp.neighbours(i), 1) for i in range(3)]
        result = policy_iteration(
            ocp,
            bases,
            [difference_policy(i, 2.0) for i in range(3)],
            settings=PISettings(samples=60, max_iterations=15),
        )
        assert result.status in PI_STATUSES
        if result.status != "not_admissible":
            assert all(np.all(np.isfinite(t)) for t in result.theta)
            assert len(result.history[-1].residual_norm) == 3  # reported, not hidden


def test_hamiltonian_agrees_with_an_independent_sympy_derivation():
    ocp = ring_ocp(preset("report_nonlinear_1"))
    bases = [make_basis("quadratic", i, ocp.neighbours(i), 1) for i in range(3)]
    residuals = Residuals(ocp, bases)
    xs = sympy.symbols("x0_0 x1_0 x2_0", real=True)
    us = sympy.symbols("u0 u1 u2", real=True)
    i = 1
    theta = np.array([0.7, -0.2, 1.3])[: bases[i].size]
    table = {
        s: x
        for s, x in zip(bases[i].symbols(), [xs[a] for _, a, _ in bases[i].variables], strict=True)
    }
    v = sum(float(t) * e.subs(table) for t, e in zip(theta, bases[i].expressions, strict=True))
    f = [-x + sympy.sin(x) + u for x, u in zip(xs, us, strict=True)]  # report agent 1
    j = ocp.neighbours(i)[0]
    h = (
        (xs[i] - xs[j]) ** 2
        + 0.25 * us[i] ** 2
        + sum(sympy.diff(v, xk) * fk for xk, fk in zip(xs, f, strict=True))
    )
    fun = residuals.hamiltonian(i)
    rng = np.random.default_rng(2)
    for _ in range(10):
        point, inputs = rng.normal(size=3), rng.normal(size=3)
        want = float(h.subs(dict(zip(xs, point, strict=True)) | dict(zip(us, inputs, strict=True))))
        got = float(fun(point, *inputs, theta))
        assert got == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_basis_names_and_errors():
    assert set(BASES) >= {"report", "quadratic", "polynomial"}
    assert make_basis("report", 0, [1], 1).strings() == ["(x0_0 - x1_0)**2"]
    with pytest.raises(ValueError, match="unknown"):
        make_basis("fourier", 0, [1], 1)


def test_kaczmarz_rule_31_reaches_the_least_squares_weights():
    ocp = single_agent(CONVERSE)
    basis = [make_basis("quadratic", 0, [], 2, pinned=1.0)]
    result = policy_iteration(
        ocp,
        basis,
        [lambda x: -3 * x[1]],
        settings=PISettings(method="data", update="kaczmarz", samples=40, epsilon=1e-16),
    )
    assert result.success
    np.testing.assert_allclose(result.theta[0], THETA_STAR, atol=1e-6)


def test_probing_noise_biases_the_fit_by_its_square():
    ocp = single_agent(CONVERSE)
    basis = [make_basis("quadratic", 0, [], 2, pinned=1.0)]
    errors = []
    for amplitude in (0.02, 0.04):
        result = policy_iteration(
            ocp,
            basis,
            [lambda x: -3 * x[1]],
            settings=PISettings(
                method="data", samples=40, probing=amplitude, epsilon=1e-12, max_iterations=40
            ),
        )
        errors.append(np.abs(result.theta[0] - THETA_STAR).max())
    assert 0 < errors[0] < errors[1] < 1e-1
    assert 2.5 < errors[1] / errors[0] < 5.5  # O(a^2): doubling a roughly quadruples the bias


# --- admissibility on the consensus manifold, decided numerically ---------------


def _admissible(ocp, policies):
    from optcoord.optimal.model_based.admissibility import admissibility

    res = Residuals(ocp, [make_basis("report", i, ocp.neighbours(i), 1) for i in range(3)])
    return admissibility(
        ocp, res, [ca.Function(f"u{i}", [res.x], [p(res.x)]) for i, p in enumerate(policies)]
    )


def test_agents_listed_one_by_one_are_judged_on_the_disagreement_subspace():
    # three separately built models: equal, but not the same objects (the old test compared
    # expression objects and fell back to the full state, where consensus has eigenvalue 0)
    agents = [preset("single_integrator") for _ in range(3)]
    assert agents[0].f[0] is not agents[1].f[0]
    ok, reason = _admissible(
        NetworkOCP.build(agents, RING), [difference_policy(i) for i in range(3)]
    )
    assert ok and "disagreement subspace" in reason
    # the disagreement dynamics of u_i = -(x_i - x_{i+1}) on the ring: eigenvalues -1.5 +- i 0.87
    assert "spectral abscissa -1.5" in reason


def test_heterogeneous_agents_with_an_invariant_consensus_subspace():
    fast = AgentModel.from_strings(["x"], ["u"], ["0"], [["2"]])
    agents = [preset("single_integrator"), fast, preset("single_integrator")]
    ok, reason = _admissible(
        NetworkOCP.build(agents, RING), [difference_policy(i) for i in range(3)]
    )
    assert ok and "disagreement subspace" in reason
    # the same policies with the sign reversed push the agents apart: not admissible
    bad = [lambda x, i=i: x[i] - x[(i + 1) % 3] for i in range(3)]
    ok, reason = _admissible(NetworkOCP.build(agents, RING), bad)
    assert not ok and "disagreement subspace" in reason and ">= 0" in reason


def test_a_consensus_subspace_that_is_not_invariant_is_said_so():
    leaky = AgentModel.from_strings(["x"], ["u"], ["-x"], [["1"]])
    agents = [leaky, preset("single_integrator"), preset("single_integrator")]
    ok, reason = _admissible(
        NetworkOCP.build(agents, RING), [difference_policy(i) for i in range(3)]
    )
    assert "not invariant" in reason and "full state" in reason
    # on the full state the drift -x_0 makes the ring's zero mode stable: Hurwitz
    assert ok


def test_listing_agents_or_counting_them_gives_the_same_iteration():
    from optcoord.io.problem_file import problem_from_dict
    from optcoord.jobs.pi import run_pi

    one = {"preset": "single_integrator", "initial": [0.1]}
    common = {"network": {"matrices": [RING.tolist()]}, "cost": {"Q": 1.0, "R": 0.25}}
    listed = problem_from_dict({**common, "agents": [one, one, one]})
    counted = problem_from_dict({**common, "agents": [{**one, "count": 3}]})
    a, _ = run_pi(listed, method="model", basis="quadratic")
    b, _ = run_pi(counted, method="model", basis="quadratic")
    assert a.status == b.status != "not_admissible"
    for ta, tb in zip(a.theta, b.theta, strict=True):
        np.testing.assert_allclose(ta, tb, rtol=1e-12, atol=1e-14)


# --- `converged` is earned -------------------------------------------------------


def _quartic_basis():
    b0 = make_basis("quadratic", 0, [], 1, pinned=1.0)
    x, lead = (sympy.Symbol(v[0], real=True) for v in b0.variables)
    return [type(b0)(0, b0.variables, ((x - lead) ** 4,), "quartic", 1)]


@pytest.mark.parametrize("method", ["model", "data"])
def test_weights_that_stop_at_a_destabilising_policy_are_not_converged(method):
    # x' = x + u; V = theta x^4 gives u = -2 theta x^3, whose linearisation leaves x' = x
    ocp = NetworkOCP.build([AgentModel.linear([[1.0]], [[1.0]])], [[1]], pinning=[1.0])
    result = policy_iteration(
        ocp,
        _quartic_basis(),
        [lambda x: -2 * x[0]],
        settings=PISettings(method=method, samples=50, max_iterations=60),
    )
    assert result.status == "final_not_admissible" and not result.success
    assert "final policy" in result.message and "real part 1 >= 0" in result.message


def test_a_basis_that_cannot_represent_v_is_an_inaccurate_evaluation():
    ocp = ring_ocp()
    bases = [make_basis("report", i, ocp.neighbours(i), 1) for i in range(3)]
    result = policy_iteration(
        ocp, bases, [difference_policy(i) for i in range(3)], settings=PISettings(samples=60)
    )
    assert result.status == "evaluation_inaccurate" and not result.success
    worst = max(result.history[-1].relative_residual)
    assert worst > 0.1 and f"{worst:.3g}" in result.message
    # the full-information quadratic basis represents V_i exactly: converged, residual tiny
    everyone = [make_basis("quadratic", i, [j for j in range(3) if j != i], 1) for i in range(3)]
    exact = policy_iteration(
        ocp, everyone, [difference_policy(i) for i in range(3)], settings=PISettings(samples=60)
    )
    assert exact.status == "converged" and max(exact.history[-1].relative_residual) < 1e-9


def test_a_kaczmarz_estimate_short_of_its_fixed_point_is_stalled():
    ocp = single_agent(CONVERSE)
    basis = [make_basis("quadratic", 0, [], 2, pinned=1.0)]
    settings = PISettings(method="data", update="kaczmarz", samples=40, epsilon=1e-2, max_sweeps=2)
    result = policy_iteration(ocp, basis, [lambda x: -3 * x[1]], settings=settings)
    assert result.status == "stalled" and result.agent == 0
    assert result.history[-1].fixed_point_error[0] > 1e-3 and "Kaczmarz" in result.message
    # with room to sweep, the same run converges to the known weights
    settings = PISettings(method="data", update="kaczmarz", samples=40, epsilon=1e-16)
    result = policy_iteration(ocp, basis, [lambda x: -3 * x[1]], settings=settings)
    assert result.status == "converged" and max(result.history[-1].fixed_point_error) < 1e-9
    np.testing.assert_allclose(result.theta[0], THETA_STAR, atol=1e-7)


def test_monotone_is_recorded_in_both_directions():
    from optcoord.optimal.model_based.policy_iteration import IterationRecord, _monotone

    def record(values):
        return IterationRecord((), (), (), (), (np.asarray(values),), 0.0)

    assert _monotone([record([3.0, 2.0]), record([2.5, 2.0]), record([2.4, 1.9])])
    assert not _monotone([record([3.0, 2.0]), record([2.5, 2.1])])  # agent 0 rose at state 1
    assert not _monotone([record([1.0]), record([1.0 + 1e-8])])  # above the 1e-9 relative slack
    assert _monotone([record([1.0]), record([1.0 + 1e-10])])  # within it


@pytest.mark.parametrize(
    "options",
    [
        {"method": "model"},
        {"method": "data", "integral": "exact", "intervals": 2},
        {"method": "data", "integral": "exact", "probing": 0.1},
        {"method": "data", "integral": "trapezoid", "steps": 5},
    ],
)
def test_regressions_built_once_equal_those_of_composed_policies(options):
    # iterations after the first evaluate Functions of the weights built once; they must give
    # the rows and targets of the improved policies composed into the dynamics afresh
    from optcoord.optimal.model_based.evaluation import evaluation_regression

    n = 3
    links = np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]], dtype=bool)
    ocp = NetworkOCP.build([preset("single_integrator")] * n, links, r=0.25, pinning=[1, 0, 0])
    bases = [make_basis("quadratic", i, [int(np.flatnonzero(links[i])[0])], 1) for i in range(n)]
    res = Residuals(ocp, bases)
    rng = np.random.default_rng(4)
    theta = [rng.uniform(0.2, 1.0, b.size) for b in bases]
    composed = [
        ca.Function(f"u{i}", [res.x], [res.minimizer(i)(res.x, theta[i])]) for i in range(n)
    ]
    s = PISettings(samples=6, **options)
    states = rng.uniform(-1, 1, (6, ocp.state_size))
    rows, targets = evaluation_regression(res, 1, composed, states, s, rng)
    fast_rows, fast_targets = evaluation_regression(res, 1, composed, states, s, rng, theta)
    np.testing.assert_allclose(fast_rows, rows, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(fast_targets, targets, rtol=1e-10, atol=1e-12)
    assert np.abs(rows).max() > 0.1  # not a trivially zero regression
