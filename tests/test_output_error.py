"""Output-error identification of linear agents and policy iteration on the identified network,
against independent answers: scipy's matrix exponential for the Runge-Kutta maps, polynomials
for the interpolation of the inputs, solve_ivp's trajectories of known agents (the records),
python-control's ``care`` for the values, and finite differences of ``care`` for the
propagated uncertainty."""

import json

import casadi as ca
import control
import numpy as np
import pytest
import sympy
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from optcoord.cli import main
from optcoord.errors import SpecError
from optcoord.io.examples import example_path
from optcoord.io.records import Record, write_record
from optcoord.model.agents import AgentModel
from optcoord.optimal.bases import make_basis
from optcoord.optimal.from_data.identified_pi import identified_policy_iteration
from optcoord.optimal.from_data.output_error import (
    identify_linear,
    midpoint_inputs,
    runge_kutta_maps,
)
from optcoord.optimal.network_ocp import NetworkOCP
from studies.recorded_data import probed_episodes

UNSTABLE = str(example_path("unstable_agent.toml"))
"""The shipped problem of the 2-state agent (A2, B2, initial policy -K2 x), by absolute path."""

A2 = np.array([[0.0, 1.0], [1.0, -1.0]])
"""An unstable agent (eigenvalues 0.62 and -1.62)."""
B2 = np.array([[0.0], [1.0]])
K2 = np.array([[3.0, 2.0]])
"""Its behaviour gain (closed loop Hurwitz)."""


def _record(rhs, n, *, episodes=2, horizon=6.0, dt=0.01, sigma=0.0, seed=0):
    """Episodes of ``x' = rhs(x, u)`` under ``u = -K2 x`` plus six sinusoids in [0.5, 8] rad/s
    (solve_ivp's DOP853, tolerance 1e-11), with Gaussian noise of ``sigma`` on the states."""
    rng = np.random.default_rng(seed)
    exact = probed_episodes(
        rhs,
        lambda x: -(K2[:, :n] @ x)[0],
        lambda r: r.uniform(-1, 1, n),
        rng,
        episodes=episodes,
        horizon=horizon,
        dt=dt,
        amplitude=0.5,
        band=(0.5, 8.0),
        sinusoids=6,
    )
    noisy = exact.x + sigma * rng.standard_normal(exact.x.shape)
    return Record.from_arrays(exact.t, noisy, exact.u, exact.episode)


def _linear(x, u):
    return A2 @ x + B2[:, 0] * u


@pytest.fixture(scope="module")
def noisy():
    return _record(_linear, 2, episodes=3, sigma=1e-3, seed=3)


def test_the_runge_kutta_maps_are_the_exact_step_to_fifth_order():
    """For inputs affine in time the exact step is the exponential of the augmented system."""
    rng = np.random.default_rng(0)
    a, b, h = rng.normal(size=(3, 3)), rng.normal(size=(3, 2)), 0.01
    u0, slope = rng.normal(size=2), rng.normal(size=2)
    f, g0, gh, g1 = runge_kutta_maps(a, b, h)
    x = rng.normal(size=3)
    step = f @ x + g0 @ u0 + gh @ (u0 + slope * h / 2) + g1 @ (u0 + slope * h)
    big = np.zeros((7, 7))
    big[:3, :3], big[:3, 3:5], big[3:5, 5:7] = a, b, np.eye(2)
    exact = (expm(big * h) @ np.concatenate([x, u0, slope]))[:3]
    scale = np.abs(a).max() * h
    assert np.abs(step - exact).max() <= 0.1 * scale**5 * np.abs(exact).max()
    # the maps are the Runge-Kutta step's, not the exponential's: their error is well above
    # rounding (7e-12 here, against 3e-16)
    assert np.abs(step - exact).max() > 1e3 * np.finfo(float).eps * np.abs(exact).max()


@pytest.mark.parametrize("degree", [1, 3, 5])
def test_midpoints_are_exact_for_polynomials_of_their_degree(degree):
    t = np.linspace(0.0, 1.0, 12)
    coefficients = np.random.default_rng(degree).normal(size=degree + 1)
    mid = (t[:-1] + t[1:]) / 2
    found = midpoint_inputs(np.polyval(coefficients, t)[:, None], degree)[:, 0]
    np.testing.assert_allclose(found, np.polyval(coefficients, mid), atol=1e-12)
    higher = np.polyval(np.append(1.0, coefficients), t)  # one degree more: not exact
    assert (
        np.abs(
            midpoint_inputs(higher[:, None], degree)[:, 0]
            - np.polyval(np.append(1.0, coefficients), mid)
        ).max()
        > 1e-6
    )


def test_short_episodes_interpolate_with_the_samples_they_have():
    np.testing.assert_allclose(midpoint_inputs(np.array([[1.0], [3.0]])), [[2.0]])
    quadratic = np.array([[0.0], [1.0], [4.0]])  # t^2 at 0, 1, 2
    np.testing.assert_allclose(midpoint_inputs(quadratic), [[0.25], [2.25]], atol=1e-14)


def test_an_exact_record_gives_the_agent():
    fit = identify_linear(_record(_linear, 2), 0)
    assert fit.status == "identified", fit.message
    np.testing.assert_allclose(fit.a, A2, atol=1e-6)
    np.testing.assert_allclose(fit.b, B2, atol=1e-6)


def test_a_noisy_record_gives_the_agent_within_its_covariance_and_the_noise(noisy):
    fit = identify_linear(noisy, 0)
    assert fit.status == "identified", fit.message
    np.testing.assert_allclose(fit.noise, 1e-3, rtol=0.05)
    sd = np.sqrt(np.diag(fit.covariance))
    z = (fit.theta - np.concatenate([A2.ravel(), B2.ravel()])) / sd
    assert np.abs(z).max() < 4.0, z
    assert sd.max() < 5e-3  # informative: the errors are small, not only well described
    assert abs(fit.autocorrelation) < 0.1


def test_the_covariance_is_calibrated_over_noise_draws():
    """Over 12 draws the errors' spread is that of the reported covariance (the mean squared
    z-score, a chi-square of 12 x 6 degrees of freedom divided by 72, lies in [0.6, 1.5] with
    probability above 0.99)."""
    truth = np.concatenate([A2.ravel(), B2.ravel()])
    squares = []
    for seed in range(12):
        fit = identify_linear(
            _record(_linear, 2, episodes=1, horizon=4.0, sigma=1e-2, seed=seed), 0
        )
        squares.append((fit.theta - truth) ** 2 / np.diag(fit.covariance))
    assert 0.6 < np.mean(squares) < 1.5


def test_a_nonlinear_agent_is_refused_as_inadequate():
    def pendulum(x, u):
        return np.array([x[1], np.sin(3 * x[0]) - x[1] + u])

    fit = identify_linear(_record(pendulum, 2, sigma=1e-3), 0)
    assert fit.status == "model_inadequate"
    assert "not linear" in fit.message and "agent 1" in fit.message
    assert fit.autocorrelation > 0.5


def test_a_record_shorter_than_the_unknowns_is_too_short():
    rec = _record(_linear, 2, episodes=1, horizon=0.02)
    fit = identify_linear(rec, 0)
    assert fit.status == "too_short" and not fit.success
    assert "3 samples" in fit.message and "6 unknowns" in fit.message


def test_a_record_not_uniformly_sampled_is_refused():
    rec = _record(_linear, 2, episodes=1, horizon=1.0)
    t = rec.t.copy()
    t[50:] += 0.003
    skewed = Record.from_arrays(t, rec.x, rec.u, rec.episode)
    with pytest.raises(SpecError, match="not uniformly sampled"):
        identify_linear(skewed, 0)


def _problem():
    ocp = NetworkOCP.build(
        [AgentModel.linear(A2, B2)], [[1]], q=1.0, r=1.0, pinning=[1.0], leader=[0.0, 0.0]
    )
    x = ca.SX.sym("x", 2)
    policy = ca.Function("p", [x], [-ca.mtimes(ca.DM(K2), x)])
    return ocp, [make_basis("quadratic", 0, [], 2, pinned=1.0)], [policy]


def _weights(a, b):
    p = control.care(a, b, np.eye(2), np.eye(1))[0]
    return np.array([p[0, 0], 2 * p[0, 1], p[1, 1]])


def test_policy_iteration_on_the_identified_agent_reaches_care_within_its_estimate(noisy):
    ocp, bases, policies = _problem()
    result = identified_policy_iteration(noisy, ocp, bases, policies, tolerance=0.05)
    assert result.status == "converged", result.message
    truth = _weights(A2, B2)
    error = np.abs(result.theta[0] - truth).max() / np.abs(truth).max()
    assert error <= result.error_estimate <= 0.05
    identified = _weights(result.fits[0].a, result.fits[0].b)
    np.testing.assert_allclose(result.theta[0], identified, rtol=1e-8)


def test_the_propagated_spread_is_that_of_care_by_finite_differences(noisy):
    """The weights' covariance J C J^T, plus the discretisation's change (J d)^2, with J the
    central differences of care over the model's entries, against the reruns along the
    principal directions and the discretisation's change."""
    ocp, bases, policies = _problem()
    result = identified_policy_iteration(noisy, ocp, bases, policies, tolerance=0.05)
    fit = result.fits[0]
    jac = np.empty((3, fit.theta.size))
    for k in range(fit.theta.size):
        step = np.zeros(fit.theta.size)
        step[k] = 1e-6
        up, down = fit.theta + step, fit.theta - step
        jac[:, k] = (
            _weights(up[:4].reshape(2, 2), up[4:, None])
            - _weights(down[:4].reshape(2, 2), down[4:, None])
        ) / 2e-6
    expected = np.sqrt(np.diag(jac @ fit.covariance @ jac.T) + (jac @ fit.discretisation) ** 2)
    np.testing.assert_allclose(result.theta_sd[0], expected, rtol=0.05)


def test_a_tolerance_below_the_estimate_is_inaccurate_not_converged(noisy):
    ocp, bases, policies = _problem()
    result = identified_policy_iteration(noisy, ocp, bases, policies, tolerance=1e-6)
    assert result.status == "evaluation_inaccurate" and not result.success
    assert f"{result.error_estimate:.2g}" in result.message and "1e-06" in result.message


def test_identification_failure_is_the_status_with_the_agent():
    def pendulum(x, u):
        return np.array([x[1], np.sin(3 * x[0]) - x[1] + u])

    ocp, bases, policies = _problem()
    result = identified_policy_iteration(_record(pendulum, 2, sigma=1e-3), ocp, bases, policies)
    assert result.status == "identification_failed" and result.theta == ()
    assert "model_inadequate" in result.message and "agent 1" in result.message


def test_the_command_learns_by_output_error_and_writes_the_models(tmp_path, noisy, capsys):
    example = UNSTABLE
    write_record(tmp_path / "rec.npz", noisy)
    out = tmp_path / "run"
    code = main(
        [
            "pi",
            example,
            "--data",
            str(tmp_path / "rec.npz"),
            "--algorithm",
            "output-error",
            "--tolerance",
            "0.05",
            "--out",
            str(out),
        ]
    )
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert "identified agent 1" in printed
    document = json.loads((out / "pi.json").read_text())
    assert document["algorithm"] == "output-error" and document["status"] == "converged"
    block = document["agents"][0]
    np.testing.assert_allclose(block["identified"]["a"], A2, atol=0.02)
    truth = _weights(A2, B2)
    error = np.abs(np.array(block["theta"]) - truth).max() / np.abs(truth).max()
    assert error <= document["error_estimate"] <= 0.05
    assert len(block["theta_sd"]) == 3


@pytest.mark.parametrize(("sigma", "rel"), [(0.0, 1e-6), (1e-3, None)])
def test_on_the_ring_the_pooled_model_reaches_the_nash_values(tmp_path, capsys, sigma, rel):
    """The report's ring of three single integrators (one model in the file, so one fit from
    the three agents' samples) against lq_oracles' full-information Nash equilibrium; with
    noise, within the run's own error estimate."""
    from optcoord.io.records import read_record
    from optcoord.optimal.oracles.lq_oracles import LQNetwork, consensus_start, nash_equilibrium

    ring = example_path("report_mpi_ring.toml")
    path = tmp_path / "ring.npz"
    made = ["record", str(ring), "--out", str(path), "--episodes", "2", "--horizon", "5"]
    assert main(made) == 0
    exact = read_record(path)
    noise = sigma * np.random.default_rng(7).standard_normal(exact.x.shape)
    noisy = tmp_path / "noisy.npz"
    write_record(noisy, Record.from_arrays(exact.t, exact.x + noise, exact.u, exact.episode))
    out = tmp_path / "run"
    args = ["pi", str(ring), "--data", str(noisy), "--algorithm", "output-error"]
    assert main([*args, "--information", "full", "--out", str(out)]) == 0, capsys.readouterr()
    assert capsys.readouterr().out.count("identified agents 1, 2, 3") == 1
    document = json.loads((out / "pi.json").read_text())
    links = [[1, 1, 0], [0, 1, 1], [1, 0, 1]]
    net = LQNetwork.build([[[0.0]]] * 3, [[[1.0]]] * 3, links, q=1.0, r=0.25)
    nash = nash_equilibrium(net, consensus_start(net))
    assert nash.success
    bound = rel or document["error_estimate"]
    assert bound <= 1e-3
    for i, agent in enumerate(document["agents"]):
        assert agent["identified"]["a"] == document["agents"][0]["identified"]["a"]
        rng = np.random.default_rng(i)
        for x in rng.normal(size=(4, 3)):
            point = {v[0]: x[v[1]] for v in agent["variables"]}
            value = sum(
                w * float(sympy.sympify(f).subs(point))
                for w, f in zip(agent["theta"], agent["basis"], strict=True)
            )
            truth = x @ nash.values[i] @ x
            assert abs(value - truth) <= bound * np.abs(nash.values[i]).max() * (x @ x)


def test_the_jacobian_is_that_of_central_differences(noisy):
    from optcoord.optimal.from_data.output_error import _Episodes

    parts = noisy.episodes()
    data = _Episodes(
        tuple(noisy.x[p, 0] for p in parts),
        tuple(noisy.u[p, 0] for p in parts),
        tuple(midpoint_inputs(noisy.u[p, 0]) for p in parts),
        0.01,
    )
    theta = np.concatenate([A2.ravel(), B2.ravel()]) + 0.05
    weights = np.array([1.0, 4.0])
    jac = data.jacobian(theta, weights)
    for j in range(theta.size):
        step = np.zeros(theta.size)
        step[j] = 1e-6
        central = (
            data.residual(theta + step, weights) - data.residual(theta - step, weights)
        ) / 2e-6
        np.testing.assert_allclose(jac[:, j], central, rtol=1e-5, atol=1e-7 * np.abs(central).max())


def _unprobed(sigma):
    """The agent under its feedback alone: the record sees A - B K2, never A and B apart."""
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 6.0, 0.01)
    parts = []
    for episode in range(2):
        sol = solve_ivp(
            lambda s, x: (A2 - B2 @ K2) @ x,
            (0, t[-1]),
            rng.uniform(-1, 1, 2),
            t_eval=t,
            rtol=1e-11,
            atol=1e-13,
        )
        parts.append((t + 7 * episode, sol.y.T, -(sol.y.T @ K2.T), np.full(t.size, episode)))
    x = np.concatenate([p[1] for p in parts])
    x = x + sigma * rng.standard_normal(x.shape)
    u = np.concatenate([p[2] for p in parts])
    return Record.from_arrays(
        np.concatenate([p[0] for p in parts]),
        x[:, None],
        u[:, None],
        np.concatenate([p[3] for p in parts]),
    )


def test_a_record_without_probing_is_not_excited():
    fit = identify_linear(_unprobed(0.0), 0)
    assert fit.status == "not_excited" and not fit.success
    assert fit.excitation < 1e-7 and "probing" in fit.message
    probed = identify_linear(_record(_linear, 2), 0)
    assert probed.excitation > 1e-3


def test_without_probing_under_noise_the_uncertainty_says_so():
    """Noise lifts the Jacobian's null direction above rounding: the fit is reported, and its
    covariance covers the error (A and B apart are off by far more than 10%)."""
    fit = identify_linear(_unprobed(1e-3), 0)
    truth = np.concatenate([A2.ravel(), B2.ravel()])
    assert np.abs(fit.theta - truth).max() > 0.1
    assert np.all(np.abs(fit.theta - truth) <= 4 * np.sqrt(np.diag(fit.covariance)))


def test_a_solver_out_of_evaluations_is_not_converged():
    fit = identify_linear(_record(_linear, 2, sigma=1e-3), 0, max_evaluations=1)
    assert fit.status == "not_converged" and "agent 1" in fit.message


def test_several_inputs_and_states_are_identified():
    rng = np.random.default_rng(4)
    a = rng.normal(size=(3, 3)) - 1.5 * np.eye(3)
    b = rng.normal(size=(3, 2))
    t = np.arange(0.0, 5.0, 0.01)
    freq = rng.uniform(0.5, 8.0, (2, 5))

    def inputs(s):
        return np.sin(np.outer(s, freq[0])).sum(axis=1), np.cos(np.outer(s, freq[1])).sum(axis=1)

    sol = solve_ivp(
        lambda s, x: a @ x + b @ np.array([v[0] for v in inputs(np.array([s]))]),
        (0, t[-1]),
        rng.normal(size=3),
        t_eval=t,
        rtol=1e-11,
        atol=1e-13,
        method="DOP853",
    )
    u = np.stack(inputs(t), axis=1)
    fit = identify_linear(Record.from_arrays(t, sol.y.T[:, None], u[:, None]), 0)
    assert fit.status == "identified", fit.message
    np.testing.assert_allclose(fit.a, a, atol=1e-6)
    np.testing.assert_allclose(fit.b, b, atol=1e-6)


def test_an_inaccurate_noisy_off_policy_run_names_output_error(tmp_path, noisy, capsys):
    write_record(tmp_path / "rec.npz", noisy)
    args = ["pi", UNSTABLE, "--data", str(tmp_path / "rec.npz")]
    assert main([*args, "--tolerance", "1e-6", "--out", str(tmp_path / "run")]) == 1
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("EVALUATION_INACCURATE") and "--algorithm output-error" in first


def test_the_optimality_report_compares_the_policy_learned_by_output_error(tmp_path, noisy, capsys):
    write_record(tmp_path / "rec.npz", noisy)
    args = [
        "optimality",
        UNSTABLE,
        "--data",
        str(tmp_path / "rec.npz"),
    ]
    out = tmp_path / "report"
    code = main([*args, "--algorithm", "output-error", "--tolerance", "0.05", "--out", str(out)])
    assert code == 0, capsys.readouterr().out
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "converged"
    assert "estimated relative error" in report["message"]


def test_an_agent_output_error_cannot_identify_is_exit_2_naming_the_record(tmp_path, capsys):
    def pendulum(x, u):
        return np.array([x[1], np.sin(3 * x[0]) - x[1] + u])

    path = tmp_path / "rec.npz"
    write_record(path, _record(pendulum, 2, sigma=1e-3))
    args = ["optimality", UNSTABLE, "--data", str(path)]
    assert main([*args, "--algorithm", "output-error", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "model_inadequate" in err[0]


@pytest.mark.parametrize("dt", [0.03, 0.08])
def test_coarse_sampling_is_bounded_by_the_discretisation_change(dt):
    """An exact record sampled at w h up to 0.64: the fit's error is within the change that the
    cubic interpolation makes, and the value's within the run's estimate."""
    record = _record(_linear, 2, dt=dt, horizon=12.0)
    fit = identify_linear(record, 0)
    assert fit.status == "identified", fit.message
    error = np.abs(fit.theta - np.concatenate([A2.ravel(), B2.ravel()])).max()
    assert 0 < error <= np.abs(fit.discretisation).max()
    ocp, bases, policies = _problem()
    result = identified_policy_iteration(record, ocp, bases, policies)
    truth = _weights(A2, B2)
    value_error = np.abs(result.theta[0] - truth).max() / np.abs(truth).max()
    assert result.status == "converged" and value_error <= result.error_estimate <= 1e-3


def test_a_moving_leader_is_sent_to_the_model_free_learner(tmp_path, capsys):
    """Tracking a moving leader needs the agents' drift equal to the leader's; identified
    drifts differ by their error, so the initial policy is not admissible, and the message
    says why and what to use."""

    problem = str(example_path("oscillating_leader.toml"))
    path = tmp_path / "rec.npz"
    made = ["record", problem, "--out", str(path), "--episodes", "2", "--horizon", "5"]
    assert main(made) == 0
    args = ["pi", problem, "--data", str(path), "--algorithm", "output-error"]
    capsys.readouterr()
    assert main([*args, "--out", str(tmp_path / "run")]) == 1
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("NOT_ADMISSIBLE") and "--algorithm off-policy" in first


def test_the_noise_estimate_counts_the_fits_degrees_of_freedom():
    """Twenty episodes of 21 samples: each state's residuals have 420 - 20 - 3 degrees of
    freedom (a start state per episode, the entries), and the estimate of sigma^2 is unbiased
    over 8 draws (0.995 measured; counting the start states the other way gives 0.90)."""
    ratios = []
    for seed in range(8):
        record = _record(_linear, 2, episodes=20, horizon=0.2, sigma=1e-2, seed=seed)
        ratios.append(identify_linear(record, 0).noise ** 2 / 1e-4)
    assert abs(np.mean(ratios) - 1.0) < 0.045


def test_without_probing_policy_iteration_is_inaccurate_by_its_own_estimate():
    ocp, bases, policies = _problem()
    result = identified_policy_iteration(_unprobed(1e-3), ocp, bases, policies)
    assert result.status == "evaluation_inaccurate" and result.error_estimate > 0.5
    truth = _weights(A2, B2)
    error = np.abs(result.theta[0] - truth).max() / np.abs(truth).max()
    assert error <= result.error_estimate


def test_the_residual_autocorrelation_pools_the_episodes_state_by_state():
    from optcoord.optimal.from_data.output_error import _autocorrelations, _Episodes

    rng = np.random.default_rng(5)
    first = rng.normal(size=(40, 2))
    second = rng.normal(size=(25, 2)) * [1.0, 10.0]
    second[:, 0] = np.cumsum(second[:, 0])  # correlated in state 0
    episodes = (first, second)
    inputs = tuple(np.zeros((e.shape[0], 1)) for e in episodes)
    data = _Episodes(episodes, inputs, tuple(midpoint_inputs(u) for u in inputs), 0.1)
    found = _autocorrelations(data, [np.zeros_like(e) for e in episodes])
    for j in range(2):
        lagged = sum((e[1:, j] * e[:-1, j]).sum() for e in episodes)
        power = sum((e[:, j] ** 2).sum() for e in episodes)
        assert found[j] == pytest.approx(lagged / power, rel=1e-12)
    assert found[0] > 0.5 > abs(found[1])


def test_the_runge_kutta_maps_are_the_classical_step_written_out():
    """Against the four stages evaluated one by one, with an input matrix holding exact
    zeros."""
    rng = np.random.default_rng(1)
    a, h = rng.normal(size=(3, 3)), 0.05
    b = np.array([[0.0, 1.0], [2.0, 0.0], [0.0, -1.0]])
    x, u0, uh, u1 = rng.normal(size=3), rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
    k1 = a @ x + b @ u0
    k2 = a @ (x + h / 2 * k1) + b @ uh
    k3 = a @ (x + h / 2 * k2) + b @ uh
    k4 = a @ (x + h * k3) + b @ u1
    stepped = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    f, g0, gh, g1 = runge_kutta_maps(a, b, h)
    np.testing.assert_allclose(f @ x + g0 @ u0 + gh @ uh + g1 @ u1, stepped, rtol=1e-14, atol=1e-15)


def test_midpoints_use_the_centred_window_inside_and_the_first_or_last_at_the_ends():
    u = np.sin(np.linspace(0.0, 3.0, 9))[:, None] + np.linspace(0.0, 3.0, 9)[:, None] ** 2
    v = u[:, 0]
    cubic = midpoint_inputs(u, 3)[:, 0]
    np.testing.assert_allclose(cubic[1:-1], (-v[:-3] + 9 * v[1:-2] + 9 * v[2:-1] - v[3:]) / 16)
    np.testing.assert_allclose(cubic[0], (5 * v[0] + 15 * v[1] - 5 * v[2] + v[3]) / 16)
    np.testing.assert_allclose(cubic[-1], (5 * v[-1] + 15 * v[-2] - 5 * v[-3] + v[-4]) / 16)
    quintic = midpoint_inputs(u)[:, 0]  # the default degree
    inner = 3 * v[:-5] - 25 * v[1:-4] + 150 * v[2:-3] + 150 * v[3:-2] - 25 * v[4:-1] + 3 * v[5:]
    np.testing.assert_allclose(quintic[2:-2], inner / 256)
    ends = np.array([63, 315, -210, 126, -45, 7]) / 256
    np.testing.assert_allclose(quintic[0], ends @ v[:6])
    np.testing.assert_allclose(quintic[-1], ends @ v[::-1][:6])
