"""Learning from records whose states are measured with noise, against independent answers:
python-control's `care` for the learned value, sympy's Gaussian moments for the corrected
features, a covariance built sample by sample for the normal-matrix correction, Monte Carlo for
the smoother's noise, and solve_ivp's trajectories (the recorded-data study's 3-state agent,
which the learner never sees)."""

import json

import numpy as np
import pytest
import sympy
from scipy.integrate import simpson

from optcoord.cli import main
from optcoord.errors import SpecError
from optcoord.io.records import Record, write_record
from optcoord.model.agents import AgentModel
from optcoord.optimal.bases import make_basis
from optcoord.optimal.from_data.errors_in_variables import (
    corrected,
    lag_matrix,
    row_covariances,
)
from optcoord.optimal.from_data.noise import Smoother, estimate_noise, noisy_columns
from optcoord.optimal.from_data.off_policy import OffPolicySettings, off_policy_iteration
from optcoord.optimal.network_ocp import NetworkOCP
from studies.recorded_data import A3, B3, K3, probed_record, three_state_truth

A, B, K0 = A3, B3, K3


@pytest.fixture(scope="module")
def clean():
    rec = probed_record()
    return rec.t, rec.x[:, 0], rec.u[:, 0, 0], rec.episode


def _record(episodes, horizon, dt):
    rec = probed_record(episodes, horizon, dt=dt)
    return rec.t, rec.x[:, 0], rec.u[:, 0, 0], rec.episode


def _learn(t, x, u, episode, on_interval=None, **settings):
    ocp = NetworkOCP.build(
        [AgentModel.linear(A, B)], [[1]], q=1.0, r=1.0, pinning=[1.0], leader=[0.0] * 3
    )
    basis = make_basis("quadratic", 0, [], 3, pinned=1.0)
    record = Record.from_arrays(t, x[:, None, :], u[:, None, None], episode)
    s = OffPolicySettings(max_iterations=40, **settings)
    result = off_policy_iteration(
        record, ocp, [basis], [lambda states: -states @ K0.T], s, on_interval=on_interval
    )
    truth = three_state_truth()
    return result, float(np.abs(result.theta[0] - truth).max() / np.abs(truth).max())


def test_the_record_is_the_one_of_the_measurements(clean):
    x = clean[1]
    assert np.linalg.eigvals(A).real.max() > 2.0
    assert 0.05 < np.sqrt(np.mean(x**2)) < 0.07


@pytest.mark.parametrize("sigma", [1e-4, 1e-3, 1e-2])
def test_the_noise_level_is_estimated_from_the_record(clean, sigma):
    t, x, u, episode = clean
    noisy = x + sigma * np.random.default_rng(1).standard_normal(x.shape)
    parts = Record.from_arrays(t, x[:, None, :], u[:, None, None], episode).episodes()
    found = estimate_noise(noisy, parts)
    np.testing.assert_allclose(found, sigma, rtol=0.03)
    assert noisy_columns(found, noisy)


@pytest.mark.parametrize("dt", [0.002, 0.01])
def test_an_exact_record_is_not_taken_for_noise(dt):
    """At 10 ms the probing's fourth differences are 1e-3 of the signal: the higher orders
    tell them from noise."""
    t, x, u, episode = _record(episodes=1, horizon=8.0, dt=dt)
    parts = Record.from_arrays(t, x[:, None, :], u[:, None, None], episode).episodes()
    assert not noisy_columns(estimate_noise(x, parts), x)


def test_the_corrected_features_are_unbiased_to_the_gaussian_moments():
    """``corrected`` is f - 1/2 sum v_j f_jj (sympy), whose Gaussian mean is f exactly for a
    polynomial of degree <= 3 in each state; its Jacobian is the central difference."""
    y0, y1, e0, e1 = sympy.symbols("y0 y1 e0 e1", real=True)
    v = (0.3, 0.05)
    f = y0**3 * y1 + 2 * y0 * y1**2 - y1**3 + y0**2
    fix = f - sympy.Rational(1, 2) * (v[0] * sympy.diff(f, y0, 2) + v[1] * sympy.diff(f, y1, 2))
    # E over e ~ N(0, diag(v)) of fix(x + e), by the moments E e = E e^3 = 0, E e^2 = v
    shifted = sympy.expand(fix.subs({y0: y0 + e0, y1: y1 + e1}, simultaneous=True))
    moments = {0: 1, 1: 0, 2: None, 3: 0}
    mean = 0
    for term in sympy.Add.make_args(shifted):
        p0, p1 = sympy.degree(term, e0), sympy.degree(term, e1)
        m0 = v[0] if p0 == 2 else moments[p0]
        m1 = v[1] if p1 == 2 else moments[p1]
        mean += term.subs({e0: 1, e1: 1}) * m0 * m1
    assert sympy.simplify(sympy.expand(mean - f)) == 0
    fn = sympy.lambdify((y0, y1), f, "numpy")
    points = np.random.default_rng(2).normal(size=(7, 2))
    value, jac = corrected(lambda s: fn(s[:, 0], s[:, 1])[:, None], points, np.array(v))
    exact = sympy.lambdify((y0, y1), fix, "numpy")(points[:, 0], points[:, 1])
    np.testing.assert_allclose(value[:, 0], exact, rtol=1e-12, atol=1e-12)
    # the Jacobian is the central difference of step sqrt(v): f' + v f''' / 6 for a cubic
    slopes = [sympy.diff(f, y) + w / 6 * sympy.diff(f, y, 3) for y, w in ((y0, v[0]), (y1, v[1]))]
    grad = sympy.lambdify((y0, y1), slopes, "numpy")
    np.testing.assert_allclose(jac[:, 0, :], np.array(grad(*points.T)).T, rtol=1e-9)


def test_the_row_covariance_is_the_covariance_built_sample_by_sample():
    """Rows of sensitivities to smoothed noise e~_m = sum_j h_j e_{m+j}: the covariance of
    sum_m S[m] e~_m built from the raw samples' map, against the autocorrelation form."""
    rng = np.random.default_rng(3)
    rows, length, p, s = 3, 6, 2, 2
    h = rng.normal(size=5)
    sens = rng.normal(size=(rows, length, p, s))
    variance = np.array([0.7, 0.2])
    expected = np.zeros((rows, p, p))
    for k in range(rows):
        # raw samples 0 .. length + 3 feed the smoothed samples 0 .. length - 1
        mapping = np.zeros((p, s, length + h.size - 1))
        for m in range(length):
            for j in range(h.size):
                mapping[:, :, m + j] += sens[k, m] * h[j]
        for c in range(s):
            expected[k] += variance[c] * mapping[:, c, :] @ mapping[:, c, :].T
    got = row_covariances(sens, lag_matrix(np.correlate(h, h, mode="full"), length), variance)
    np.testing.assert_allclose(got, expected, rtol=1e-12)


def test_the_smoother_keeps_a_linear_trajectory_and_reports_the_noise_it_leaves(clean):
    t, x, u, episode = clean
    smoother = Smoother(201)
    record = Record.from_arrays(t, x[:, None, :], u[:, None, None], episode)
    smooth = smoother.apply(record)
    assert smooth.t.size == t.size - 4 * 200
    # x(b) - x(a) = int A x + B u on 0.2 s intervals holds for the smoothed trajectory as for
    # the recorded one: up to Simpson's error on both
    residuals = []
    for rec in (record, smooth):
        xs, us, part = rec.x[:, 0], rec.u[:, 0], rec.episodes()[0]
        worst = 0.0
        for a in range(part.start, part.stop - 100, 100):
            span = slice(a, a + 101)
            rhs = simpson(xs[span] @ A.T + us[span] @ B.T, x=rec.t[span], axis=0)
            worst = max(worst, float(np.abs(xs[a + 100] - xs[a] - rhs).max()))
        residuals.append(worst)
    assert residuals[1] < 2 * residuals[0] < 1e-8, residuals
    noise = np.random.default_rng(4).standard_normal((200_000, 1, 1))
    flat = Record.from_arrays(np.arange(200_000.0), noise, np.zeros((200_000, 1, 1)))
    short = Smoother(21)  # its noise decorrelates within 21 samples: 1% Monte Carlo error
    left = short.apply(flat).x[:, 0, 0]
    assert abs(left.var() / short.variance_factor - 1) < 0.04
    lag = float(np.mean(left[:-5] * left[5:]))
    assert abs(lag - short.autocorrelation[20 + 5]) < 0.05 * short.variance_factor


@pytest.mark.parametrize("sigma", [1e-3, 1e-2])
def test_a_noisy_record_is_learned_within_its_error_estimate(clean, sigma):
    """The measured case: 2% noise made plain least squares 98% wrong.  The noise-robust
    estimator's error is below its jackknife bound, and below 5e-3 (sigma 1e-3) and 5e-2
    (sigma 1e-2); the plain one, on the same record, is over 50% wrong."""
    t, x, u, episode = clean
    noisy = x + sigma * np.random.default_rng(5).standard_normal(x.shape)
    # the interval the data choose here (the choice: test_converged_needs_the_error_estimate...)
    result, error = _learn(t, noisy, u, episode, samples_per_interval=800)
    assert result.noise["noisy"] and result.noise["source"] == "estimated"
    assert error <= result.error_estimate, (error, result.error_estimate)
    assert error < 5.0 * sigma, error
    assert result.status == "evaluation_inaccurate"  # the bound exceeds the default 1e-3
    plain, plain_error = _learn(t, noisy, u, episode, state_noise=0.0)
    assert plain_error > 0.5 and not plain.success


def test_converged_needs_the_error_estimate_within_the_tolerance(clean):
    t, x, u, episode = clean
    noisy = x + 1e-3 * np.random.default_rng(5).standard_normal(x.shape)
    seen = []
    result, error = _learn(
        t,
        noisy,
        u,
        episode,
        on_interval=lambda steps, bound: seen.append((steps, bound)),
        state_noise=1e-3,
        evaluation_tolerance=2e-2,
    )
    assert result.status == "converged", result.message
    assert error <= result.error_estimate <= 2e-2
    assert result.noise["source"] == "given" and result.noise["sigma"] == [1e-3] * 3
    # every interval tried was reported as it finished (a progress bar's hook)
    assert seen == [(c["interval"], c["error_estimate"]) for c in result.noise["candidates"]]
    assert [c["interval"] for c in result.noise["candidates"]] == [50, 100, 200, 400, 800]
    chosen = [c for c in result.noise["candidates"] if c["interval"] == result.interval]
    assert chosen[0]["error_estimate"] == min(
        c["error_estimate"] for c in result.noise["candidates"]
    )


def test_a_noisy_record_needs_uniform_steps_and_long_episodes(clean):
    t, x, u, episode = clean
    bent = t.copy()
    bent[100:] += 1e-4
    with pytest.raises(SpecError, match=r"episode 1 is not uniformly sampled") as info:
        _learn(bent, x, u, episode, state_noise=1e-3)
    assert info.value.key == "t"
    short = episode < 1
    with pytest.raises(SpecError, match="the shortest episode has 8001 samples, the interval "):
        _learn(
            t[short],
            x[short],
            u[short],
            episode[short],
            state_noise=1e-3,
            samples_per_interval=2000,
        )


PROBLEM = """
[network]
matrices = [[[1]]]
leader = [1.0]
[[agents]]
state = ["a", "b", "c"]
input = ["u"]
f = ["0", "0", "0"]
g = [["0"], ["0"], ["1"]]
policy = ["{policy}"]
[cost]
Q = 1.0
R = 1.0
"""


def test_the_cli_reports_the_noise_and_the_error_estimate(clean, tmp_path, capsys):
    t, x, u, episode = clean
    noisy = x + 1e-3 * np.random.default_rng(5).standard_normal(x.shape)
    problem, rec = tmp_path / "agent.toml", tmp_path / "rec.npz"
    k = [float(v) for v in K0[0]]
    problem.write_text(PROBLEM.format(policy=f"-({k[0]!r})*a - ({k[1]!r})*b - ({k[2]!r})*c"))
    write_record(rec, Record.from_arrays(t, noisy[:, None, :], u[:, None, None], episode))
    argv = ["pi", str(problem), "--data", str(rec), "--state-noise", "0.001", "--interval", "800"]
    assert main([*argv, "--tolerance", "0.02", "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "noise: sigma 0.001..0.001 (given); smoothed over" in out
    info = json.loads((tmp_path / "o" / "pi.json").read_text())
    assert info["status"] == "converged" and info["tolerance"] == 0.02
    assert info["error_estimate"] <= 0.02 and info["noise"]["noisy"] is True
    assert info["samples_per_interval"] == 800 == info["noise"]["window"] // 2
    error = (
        np.abs(np.array(info["agents"][0]["theta"]) - three_state_truth()).max()
        / three_state_truth().max()
    )
    assert error <= info["error_estimate"]
    np.testing.assert_allclose(info["noise"]["seen"], 1e-3, rtol=0.03)  # the record's own
    assert "warning" not in out
    # a noise level ten times the record's is used as given, with a warning
    overstated = [*argv[:4], "--state-noise", "0.01", "--interval", "800"]
    main([*overstated, "--out", str(tmp_path / "q")])
    out = capsys.readouterr().out
    assert "warning: the given --state-noise 0.01 is 10 times what the record shows" in out
    assert main([*argv[:4], "--state-noise", "-1", "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("--state-noise: state_noise: expected a number >= 0, got -1.0")
    assert "\n" not in err and not (tmp_path / "p").exists()


def test_the_noise_floor_sensitivities_are_the_trajectories_finite_differences():
    """The bound's variational equations against central differences of solve_ivp's
    trajectories with A and B perturbed (the bound's own integration is not used)."""
    from scipy.integrate import solve_ivp
    from scipy.interpolate import CubicSpline

    from studies.noise_floor import _variational, fisher_information, median_bound

    rec = probed_record(1, 1.0)
    t, x, u = rec.t[:151], rec.x[:151, 0], rec.u[:151, 0, 0]
    sens = _variational(t, u, x[0])[:, 3:].reshape(-1, 3, 15)
    spline = CubicSpline(t, u)

    def trajectory(a, b, x0):
        sol = solve_ivp(
            lambda s, z: a @ z + b[:, 0] * spline(s),
            (t[0], t[-1]),
            x0,
            t_eval=t,
            rtol=1e-10,
            atol=1e-12,
            method="DOP853",
        )
        return sol.y.T

    def central(k, h):
        da, db, dx = np.zeros(9), np.zeros(3), np.zeros(3)
        (da if k < 9 else db if k < 12 else dx)[k % 9 if k < 12 else k - 12] = h
        plus = trajectory(A + da.reshape(3, 3), B + db[:, None], x[0] + dx)
        minus = trajectory(A - da.reshape(3, 3), B - db[:, None], x[0] - dx)
        return (plus - minus) / (2 * h)

    for k in (0, 5, 8, 10, 13):
        # 1e-4: the inputs' spline has a third derivative that jumps at every sample, so two
        # integrations of it agree to about 1e-5 (a wrong entry of the equations is off by O(1))
        reference = central(k, 1e-3)
        assert np.abs(sens[:, :, k] - reference).max() <= 1e-4 * np.abs(reference).max()
    # the bound scales with the noise, and more segments of the same data know less
    fisher = fisher_information(rec, 250)
    low, high = median_bound(fisher, 1e-3), median_bound(fisher, 1e-2)
    assert high[0] == pytest.approx(10 * low[0], rel=1e-12)
    assert median_bound(fisher_information(rec, 125), 1e-3)[0] > low[0]
