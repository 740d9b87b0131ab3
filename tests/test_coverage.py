import numpy as np
import pytest
from scipy.integrate import solve_ivp

from optcoord.apps.coverage import deploy_gradient, follow_point, off_centre
from optcoord.apps.coverage_geometry import ConvexPolygon, voronoi_cells
from verify.coverage import check_centroidal, check_cost_nonincreasing

SQUARE = ConvexPolygon([[0, 0], [4, 0], [4, 4], [0, 4]])


def test_follow_point_is_the_exact_linearised_unicycle():
    rng = np.random.default_rng(0)
    poses = np.column_stack([rng.normal(size=(4, 2)), rng.uniform(-3, 3, 4)])
    u = rng.normal(size=(4, 2))
    b, dt = 0.2, 0.7
    got = follow_point(poses, u, b, dt)
    for k in range(4):  # reference: integrate (71) with [v, w] = T(theta)^{-1} u numerically

        def rhs(_, z, uk=u[k]):
            c, s = np.cos(z[2]), np.sin(z[2])
            v, w = c * uk[0] + s * uk[1], (-s * uk[0] + c * uk[1]) / b
            return [v * c, v * s, w]

        ref = solve_ivp(rhs, (0, dt), poses[k], rtol=1e-12, atol=1e-12).y[:, -1]
        np.testing.assert_allclose(got[k, :2], ref[:2], atol=1e-9)
        assert np.angle(np.exp(1j * (got[k, 2] - ref[2]))) == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(off_centre(got, b), off_centre(poses, b) + u * dt, atol=1e-12)


def grid_centroids(points, n=400):
    """Slow reference: the centroid of the grid points nearest each robot (full range)."""
    g = (np.arange(n) + 0.5) * 4.0 / n
    q = np.column_stack([np.repeat(g, n), np.tile(g, n)])
    nearest = np.argmin(np.linalg.norm(q[:, None] - points[None], axis=-1), axis=1)
    return np.array([q[nearest == i].mean(axis=0) for i in range(len(points))])


@pytest.mark.parametrize("gain", [1.0, 50.0])
def test_full_communication_deployment_decreases_the_cost_and_ends_centroidal(gain):
    rng = np.random.default_rng(1)
    poses = np.column_stack([rng.uniform(0.2, 1.5, (5, 2)), rng.uniform(-3, 3, 5)])
    result = deploy_gradient(SQUARE, poses, sample_time=0.05, gain=gain)
    assert result.success
    assert check_cost_nonincreasing(
        result.t, result.points, SQUARE.vertices, claimed=result.cost
    ).holds
    final = result.points[-1]
    assert check_centroidal(final, SQUARE.vertices, tolerance=1e-4).holds
    np.testing.assert_allclose(final, grid_centroids(final), atol=2e-2)  # independent check


def test_limited_range_deployment_runs_and_reports():
    rng = np.random.default_rng(2)
    poses = np.column_stack([rng.uniform(1.0, 3.0, (10, 2)), rng.uniform(-3, 3, 10)])
    result = deploy_gradient(SQUARE, poses, sample_time=0.05, comm_range=1.5, max_steps=400)
    # with the range limit the robots keep re-partitioning: no settling in 400 steps (the
    # coverage_limited study declares the same, with its reason)
    assert result.status == "max_steps" and "400 steps" in result.message
    assert np.all(np.isfinite(result.cost)) and result.t.size == 401


def test_the_checkers_catch_violations():
    square = SQUARE.vertices  # 4 x 4
    # one robot: J(p) = 1/2 int |q - p|^2 is smallest at the centre; walking away raises it
    path = np.array([[[2.0, 2.0]], [[1.0, 2.0]], [[0.5, 2.0]]])
    v = check_cost_nonincreasing([0, 1, 2], path, square)
    assert not v.holds and v.counterexample["first_time"] == 1.0
    # J(centre) = 1/2 * 16 * (4^2 + 4^2) / 12 = 64/3; J((1, 2)) = J(centre) + 1/2 * 16 * 1
    assert v.counterexample["rise"] == pytest.approx(8.0, rel=1e-12)
    assert check_cost_nonincreasing([0, 1, 2], path[::-1], square).holds
    # a reported cost that is not the cost of the positions is caught
    wrong = check_cost_nonincreasing([0, 1], path[:2][::-1], square, claimed=[64 / 3 + 8, 64 / 3])
    assert wrong.holds
    wrong = check_cost_nonincreasing([0, 1], path[:2][::-1], square, claimed=[64 / 3 + 8, 10.0])
    assert not wrong.holds and wrong.counterexample["actual"] == pytest.approx(64 / 3)
    off = check_centroidal([[0.5, 0.5], [3.5, 3.5]], square, tolerance=1e-3)
    # each robot's cell is a half of the square cut by x + y = 4: centroids (4/3, 4/3), (8/3, 8/3)
    named = off.counterexample["first_agent"]
    assert not off.holds and off.counterexample["distance"] == pytest.approx(np.sqrt(2) * 5 / 6)
    np.testing.assert_allclose(off.counterexample["centroid"], [(4 + 4 * named) / 3] * 2)
    assert check_centroidal([[1.0, 2.0], [3.0, 2.0]], square, tolerance=1e-12).holds


def test_verify_geometry_agrees_with_optcoord_on_random_configurations():
    from optcoord.apps.coverage_geometry import cell_moments, coverage_cost, voronoi_cells
    from verify.coverage import cell_moments as v_moments
    from verify.coverage import coverage_cells

    rng = np.random.default_rng(7)
    for comm_range in (np.inf, 1.2):
        for _ in range(20):
            p = rng.uniform(0.1, 3.9, (6, 2))
            theirs = voronoi_cells(p, SQUARE, comm_range=comm_range)
            ours = coverage_cells(p, SQUARE.vertices, comm_range=comm_range)
            for pi, a, b in zip(p, theirs, ours, strict=True):
                m, c, _ = v_moments(b, pi)
                ref = cell_moments(a)
                assert m == pytest.approx(ref.mass, rel=1e-10)
                np.testing.assert_allclose(c, ref.centroid, rtol=1e-10)
            j = sum(v_moments(b, pi)[2] for pi, b in zip(p, ours, strict=True))
            assert j == pytest.approx(coverage_cost(p, theirs), rel=1e-10)


def test_unicycle_arc_is_exact():
    from optcoord.apps.coverage import unicycle_arc

    poses = np.array([[0.3, -0.2, 0.4], [1.0, 1.0, -2.0]])
    v, w, dt = np.array([0.7, -0.3]), np.array([1.3, 0.0]), 0.9
    got = unicycle_arc(poses, v, w, dt)
    for k in range(2):
        ref = solve_ivp(
            lambda _, z, k=k: [v[k] * np.cos(z[2]), v[k] * np.sin(z[2]), w[k]],
            (0, dt),
            poses[k],
            rtol=1e-12,
            atol=1e-12,
        ).y[:, -1]
        np.testing.assert_allclose(got[k], ref, atol=1e-9)


def test_chained_period_is_exact():
    from optcoord.apps.coverage import chained_period

    z = np.array([[0.3, 0.2, -0.1], [1.0, -0.5, 0.4]])
    a1, a2, b1, b2, period = (
        np.array([0.7, -0.2]),
        0.5,
        np.array([-0.4, 0.9]),
        np.array([1.3, -0.6]),
        0.1,
    )
    w = 2 * np.pi / period
    for k in range(2):

        def rhs(t, y, k=k):
            u1 = a1[k] + a2 * np.sin(w * t)
            return [u1, b1[k] + b2[k] * np.cos(w * t), y[1] * u1]

        for tau in (0.037, period):
            ref = solve_ivp(rhs, (0, tau), z[k], rtol=1e-12, atol=1e-14).y[:, -1]
            np.testing.assert_allclose(
                chained_period(z, a1, a2, b1, b2, period, tau)[k], ref, atol=1e-11
            )


def test_consensus_based_centroid_control_agrees_on_offsets_and_detects_the_singularity():
    from optcoord.apps.coverage import deploy_chained

    five = np.array(
        [[0.5, 0.5, 0.0], [1.0, 0.6, 1.0], [0.6, 1.2, 0.3], [1.3, 1.3, -1.0], [0.9, 0.3, 0.5]]
    )
    result = deploy_chained(SQUARE, five, max_steps=2000)
    assert result.success
    offsets = result.poses[-1][:, :2] - result.centroids[-1]
    # (17)-(19) are consensus steps on x_i - C_i: the offsets agree ...
    np.testing.assert_allclose(offsets - offsets.mean(axis=0), 0.0, atol=1e-5)
    # ... the headings too (tan theta in consensus)
    assert np.ptp(result.poses[-1][:, 2]) < 1e-5
    singular = deploy_chained(SQUARE, np.array([[1.0, 1.0, 2.0], [2.0, 2.0, 0.0]]))
    assert singular.status == "singular" and "robot 0" in singular.message


def test_four_robots_reach_the_quadrant_centres_with_cost_16_over_3():
    poses = np.array([[0.7, 0.4, 0.3], [1.9, 0.6, -1.0], [0.5, 1.7, 2.0], [2.2, 2.4, 0.1]])
    result = deploy_gradient(
        SQUARE, poses, sample_time=0.05, gain=1.0, max_steps=5000, epsilon=1e-20
    )
    final = result.points[-1]
    order = np.lexsort((final[:, 0], final[:, 1]))
    np.testing.assert_allclose(final[order], [[1, 1], [3, 1], [1, 3], [3, 3]], atol=1e-5)
    # J (73) = 4 x 1/2 int over a 2 x 2 square of |q - centre|^2 = 4 x 1/2 x 8/3 = 16/3
    assert result.cost[-1] == pytest.approx(16 / 3, rel=1e-8)


def test_centroid_against_the_exact_polygon_formula():
    from optcoord.apps.coverage_geometry import cell_moments

    rng = np.random.default_rng(5)
    cell = voronoi_cells(rng.uniform(0.5, 3.5, (6, 2)), SQUARE)[0]
    x, y = cell[:, 0], cell[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    a = 0.5 * np.sum(x * yn - xn * y)
    cx = np.sum((x + xn) * (x * yn - xn * y)) / (6 * a)
    cy = np.sum((y + yn) * (x * yn - xn * y)) / (6 * a)
    m = cell_moments(cell)
    assert m.mass == pytest.approx(a, rel=1e-14)
    np.testing.assert_allclose(m.centroid, [cx, cy], rtol=1e-13)
    # the quadrature path agrees with the exact one on a constant density
    q = cell_moments(cell, lambda xx, yy: np.ones_like(xx))
    np.testing.assert_allclose(q.centroid, [cx, cy], rtol=1e-12)
