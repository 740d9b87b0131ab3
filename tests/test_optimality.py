import numpy as np
import pytest
from conftest import converse

from optcoord.jobs.optimality import compare_iterates
from optcoord.model.agents import preset
from optcoord.optimal.bases import make_basis
from optcoord.optimal.model_based.policy_iteration import PISettings, policy_iteration
from optcoord.optimal.network_ocp import NetworkOCP
from optcoord.optimal.oracles.collocation import CollocationSettings
from optcoord.optimal.oracles.lq_oracles import LQNetwork

FAST = CollocationSettings(horizon=25, intervals=150)


def resting_loop(states: int) -> dict[str, np.ndarray]:
    """A closed loop at rest at the origin (one input, one agent), for the report's figures."""
    zeros = {"x": np.zeros((3, states)), "u": np.zeros((3, 1)), "cost": np.zeros((3, 1))}
    return {"t": np.linspace(0, 1, 3), **zeros}


def test_optimal_policy_has_no_gap_and_a_suboptimal_one_a_positive_gap():
    basis = [make_basis("quadratic", 0, [], 2, pinned=1.0)]
    x0s = [[0.5, -0.3], [-0.4, 0.6]]
    comparison = compare_iterates(
        converse(),
        basis,
        [[[1.0, 0.0, 2.0]], [[0.5, 0.0, 1.0]]],
        x0s,
        collocation=FAST,
        horizon=30.0,
    )
    suboptimal, optimal = comparison.iteration(1), comparison.iteration(2)
    for row, x0 in zip(optimal, x0s, strict=True):
        v_star = 0.5 * x0[0] ** 2 + x0[1] ** 2
        assert row.best_response == pytest.approx(v_star, rel=1e-5)
        assert row.actual == pytest.approx(v_star, rel=1e-8)
        assert row.claimed == pytest.approx(v_star, rel=1e-12)
        assert abs(row.gap) < 1e-5 * v_star and row.hjb_max < 1e-10
    assert all(r.gap > 1e-3 * r.best_response for r in suboptimal)
    assert comparison.nash_gap.holds and comparison.monotone.holds
    assert comparison.converged.holds is False  # the two iterates differ


def test_a_failed_best_response_is_a_status_in_the_verdict():
    basis = [make_basis("quadratic", 0, [], 2, pinned=1.0)]
    bad = CollocationSettings(horizon=25, intervals=60, max_iterations=1)
    comparison = compare_iterates(
        converse(), basis, [[[0.5, 0.0, 1.0]]], [[1.5, -1.0]], collocation=bad, horizon=30.0
    )
    row = comparison.rows[0]
    assert row.status != "Solve_Succeeded" and np.isnan(row.best_response) and np.isnan(row.gap)
    assert not comparison.nash_gap.holds and "failed" in comparison.nash_gap.message


def test_lq_ring_references_agree_and_pi_iterates_are_compared():
    ring = np.array([[1, 1, 0], [0, 1, 1], [1, 0, 1]])
    ocp = NetworkOCP.build([preset("single_integrator")] * 3, ring, r=0.25)
    bases = [make_basis("quadratic", i, [j for j in range(3) if j != i], 1) for i in range(3)]
    result = policy_iteration(
        ocp,
        bases,
        [lambda x, i=i: -(x[i] - x[(i + 1) % 3]) for i in range(3)],
        settings=PISettings(samples=60, max_iterations=40, epsilon=1e-20),
    )
    iterates = [rec.theta for rec in result.history][-2:]
    lq = LQNetwork.build([[[0.0]]] * 3, [[[1.0]]] * 3, ring, q=1.0, r=0.25)
    comparison = compare_iterates(
        ocp,
        bases,
        iterates,
        [[0.5, 0.2, 0.3]],
        collocation=CollocationSettings(horizon=30, intervals=200),
        lq=lq,
    )
    for row in comparison.iteration(2):
        assert row.best_response == pytest.approx(row.riccati_best_response, rel=1e-5)
        # full information at the PI fixed point: the policy is the Nash equilibrium
        assert row.actual == pytest.approx(row.nash_value, rel=1e-6)
        assert row.gap == pytest.approx(0.0, abs=1e-6)
    assert comparison.nash_gap.holds


def test_a_failed_solve_is_failed_in_the_report_table_and_null_in_the_json(tmp_path):
    import json

    from optcoord.io.optimality_report import write_report
    from optcoord.optimal.model_based.policy_iteration import PIResult

    basis = [make_basis("quadratic", 0, [], 2, pinned=1.0)]
    bad = CollocationSettings(horizon=25, intervals=60, max_iterations=1)
    comparison = compare_iterates(
        converse(), basis, [[[0.5, 0.0, 1.0]]], [[1.5, -1.0]], collocation=bad, horizon=30.0
    )
    result = PIResult("converged", True, "given", (np.array([0.5, 0.0, 1.0]),), 1, (), tuple(basis))
    loop = resting_loop(2)
    data = write_report(tmp_path / "r", "converse", result, comparison, loop)
    row = data["iterations"][0]["agents"][0]
    assert row["best_response"] is None and row["gap"] is None
    saved = json.loads((tmp_path / "r" / "report.json").read_text())
    assert saved["iterations"][0]["agents"][0]["gap"] is None
    assert saved["iterations"][0]["agents"][0]["status"] != "Solve_Succeeded"
    page = (tmp_path / "r" / "report.html").read_text()
    assert "<td>failed</td>" in page and "nan" not in page.lower().replace("nash", "")


def test_a_horizon_too_short_for_the_tail_fails_the_gap_verdict():
    basis = [make_basis("quadratic", 0, [], 2, pinned=1.0)]
    short = CollocationSettings(horizon=2.0, intervals=40)
    comparison = compare_iterates(
        converse(), basis, [[[0.5, 0.0, 1.0]]], [[0.5, -0.3]], collocation=short, horizon=2.0
    )
    assert not comparison.nash_gap.holds and "lengthen the horizon" in comparison.nash_gap.message


# --- verify is independent: a bug planted in optcoord's model is seen by the checker ---------


def _pinned_integrator():
    """x' = u, cost 2 (x - 0)^2 + 0.5 u^2: V* = P x^2 with P = sqrt(2 * 0.5) = 1 (care)."""
    return NetworkOCP.build([preset("single_integrator")], [[1]], q=2.0, r=0.5, pinning=[1.0])


def _learn_and_compare():
    ocp = _pinned_integrator()
    basis = [make_basis("quadratic", 0, [], 1, pinned=1.0)]
    result = policy_iteration(
        ocp, basis, [lambda x: -x[0]], settings=PISettings(samples=20, max_iterations=30)
    )
    iterates = [rec.theta for rec in result.history][-2:]
    return compare_iterates(
        ocp, basis, iterates, [[0.8]], collocation=CollocationSettings(horizon=30, intervals=200)
    )


def test_the_unpatched_pipeline_finds_the_riccati_optimum():
    import control

    p, _, _ = control.care(np.array([[0.0]]), np.array([[1.0]]), np.array([[2.0]]), 0.5)
    comparison = _learn_and_compare()
    row = comparison.iteration(2)[0]
    assert row.actual == pytest.approx(p[0, 0] * 0.64, rel=1e-8)
    assert row.best_response == pytest.approx(p[0, 0] * 0.64, rel=1e-5)
    assert comparison.nash_gap.holds


def test_a_cost_bug_planted_in_optcoord_is_caught_by_verify(monkeypatch):
    original = NetworkOCP.running_cost

    def half_pinning(self, i, x, u_i, inputs=None):  # the cost loses half of b_i0 (x_i - x_0)^2
        cost = original(self, i, x, u_i, inputs)
        d = self.agent_state(x, i) - self.leader
        return cost - 0.5 * self.pinning[i] * (d.T @ self.q_leader @ d)

    monkeypatch.setattr(NetworkOCP, "running_cost", half_pinning)
    comparison = _learn_and_compare()
    row = comparison.iteration(2)[0]
    # the buggy learner's world is self-consistent: its best response equals its own value
    assert row.best_response == pytest.approx(row.claimed, rel=1e-5)
    # but the checker prices the policy with the problem's cost: (2 + 0.5 K^2) / (2 K) x0^2
    k = np.sqrt(1.0 / 0.5)  # the buggy optimum: P = sqrt(1 * 0.5), K = P / R
    assert row.actual == pytest.approx((2 + 0.5 * k**2) / (2 * k) * 0.64, rel=1e-8)
    assert not comparison.nash_gap.holds
    assert comparison.nash_gap.counterexample["gap"] == pytest.approx(row.gap)


def test_a_dynamics_bug_planted_in_optcoord_is_caught_by_verify(monkeypatch):
    original = NetworkOCP.dynamics
    monkeypatch.setattr(
        NetworkOCP, "dynamics", lambda self, x, u: original(self, x, [2 * v for v in u])
    )
    comparison = _learn_and_compare()
    row = comparison.iteration(2)[0]
    # the learner's best response is priced in its doubled-input world (P = 0.5: 0.32 from
    # x0 = 0.8); the checker integrates the problem's own x' = u under the same policy
    assert row.best_response == pytest.approx(0.5 * 0.64, rel=1e-5)
    assert row.gap > 0.05 * row.best_response
    assert not comparison.nash_gap.holds


def test_a_best_response_dearer_than_the_policy_is_an_inconsistent_reference():
    from optcoord.optimal.oracles.references import basis_data, problem_data
    from verify.optimality import compare_iterates as check

    ocp = _pinned_integrator()
    basis = [make_basis("quadratic", 0, [], 1, pinned=1.0)]
    theta = [[1.0]]  # V = x^2: the optimum, actual cost 0.64 from x0 = 0.8
    ref = {"best_response": 0.70, "status": "Solve_Succeeded", "best_response_tail": 0.0}
    comparison = check(problem_data(ocp), basis_data(basis), [theta], [[0.8]], [ref], horizon=30)
    row = comparison.rows[0]
    assert row.actual == pytest.approx(0.64, rel=1e-8) and row.gap == pytest.approx(-0.06)
    assert not comparison.nash_gap.holds and "costs more" in comparison.nash_gap.message
    ref["best_response"] = 0.64
    assert check(
        problem_data(ocp), basis_data(basis), [theta], [[0.8]], [ref], horizon=30
    ).nash_gap.holds


def test_verify_rejects_plain_data_it_cannot_use():
    from optcoord.optimal.oracles.references import basis_data, problem_data
    from verify.inputs import InvalidInput
    from verify.optimality import compare_iterates as check

    data = problem_data(_pinned_integrator())
    basis = basis_data([make_basis("quadratic", 0, [], 1, pinned=1.0)])
    ref = [{"best_response": 0.64, "status": "Solve_Succeeded", "best_response_tail": 0.0}]
    with pytest.raises(InvalidInput, match="references"):
        check(data, basis, [[[1.0]]], [[0.8]], ref * 2)
    with pytest.raises(InvalidInput, match="initial_states"):
        check(data, basis, [[[1.0]]], [[0.8, 0.1]], ref)
    data["agents"][0]["f"] = ["__import__('os').getcwd()"]
    with pytest.raises(InvalidInput, match="not allowed"):
        check(data, basis, [[[1.0]]], [[0.8]], ref)


def test_iterates_are_labelled_by_their_real_numbers(tmp_path):
    from optcoord.io.optimality_report import write_report
    from optcoord.optimal.model_based.policy_iteration import PIResult
    from optcoord.optimal.oracles.references import basis_data, problem_data
    from verify.optimality import compare_iterates as check

    ocp = _pinned_integrator()
    basis = [make_basis("quadratic", 0, [], 1, pinned=1.0)]
    data, bases = problem_data(ocp), basis_data(basis)
    ref = {"best_response": 0.64, "status": "Solve_Succeeded", "best_response_tail": 0.0}
    thetas = [[[2.0]], [[1.0 + 1e-6]], [[1.0]]]
    # the first and the last two of twelve iterations: rows carry 1, 11 and 12
    c = check(data, bases, thetas, [[0.8]], [ref] * 3, horizon=30, iterations=[1, 11, 12])
    assert sorted({r.iteration for r in c.rows}) == [1, 11, 12]
    # the change is measured between iterations 11 and 12 (not between 1 and 12, which is 1)
    assert c.converged.holds and "11 -> 12" in c.converged.message
    assert c.converged.witness["last_change"] == pytest.approx(1e-12, rel=1e-6)
    # a gap in the last two labels cannot be read as one iteration's change
    skip = check(data, bases, thetas[::2], [[0.8]], [ref] * 2, horizon=30, iterations=[1, 12])
    assert not skip.converged.holds and skip.converged.margin is None
    assert "not successive" in skip.converged.no_margin
    result = PIResult("converged", True, "given", (np.array([1.0]),), 12, (), tuple(basis))
    loop = resting_loop(1)
    report = write_report(tmp_path / "r", "pinned", result, c, loop)
    assert [it["iteration"] for it in report["iterations"]] == [1, 11, 12]
    with pytest.raises(ValueError, match="increasing"):
        check(data, bases, thetas, [[0.8]], [ref] * 3, iterations=[1, 12, 11])


DOUBLE_RING = (
    "[network]\nmatrices = [[[1, 1, 0], [0, 1, 1], [1, 0, 1]]]\nleader = [1.0, 1.0, 1.0]\n"
    + "".join(
        f'[[agents]]\nstate = ["p", "v"]\ninput = ["u"]\nf = ["v", "0"]\ng = [["0"], ["1"]]\n'
        f'policy = ["-p - 2*v"]\ninitial = {x0}\n'
        for x0 in ([1.0, 0.0], [-0.5, 0.3], [0.2, -0.1])
    )
    + "[cost]\nQ = 1.0\nR = 1.0\n"
)


@pytest.fixture(scope="module")
def double_ring_report(tmp_path_factory):
    """``optimality`` on the double-integrator ring (quadratic basis): its run directory."""
    from optcoord.cli import main

    folder = tmp_path_factory.mktemp("double_ring")
    path = folder / "ring.toml"
    path.write_text(DOUBLE_RING)
    assert main(["optimality", str(path), "--basis", "quadratic", "--out", str(folder / "r")]) in (
        0,
        1,
    )
    return folder / "r"


def test_double_integrators_get_their_nash_column_from_an_admissible_start(double_ring_report):
    """Three double integrators on the directed ring, all pinned: from the consensus start
    (velocity feedback only) the first best response is not stabilisable, so the Nash oracle
    starts from the iterates' admissible policies; its values equal coupled Riccati equations
    solved here by Lyapunov iterations (scipy) from the file's own policy."""
    import json

    import scipy.linalg as sla
    from conftest import lyapunov_nash

    report = json.loads((double_ring_report / "report.json").read_text())
    a = sla.block_diag(*[np.array([[0.0, 1.0], [0.0, 0.0]])] * 3)
    bs = [np.kron(np.eye(3)[:, [i]], np.array([[0.0], [1.0]])) for i in range(3)]
    ms = []
    for i, j in ((0, 1), (1, 2), (2, 0)):  # agent i receives from j, and is pinned
        d = np.eye(3)[i] - np.eye(3)[j]
        ms.append(np.kron(np.outer(d, d) + np.outer(np.eye(3)[i], np.eye(3)[i]), np.eye(2)))
    rs = [[np.eye(1) if j == i else np.zeros((1, 1)) for j in range(3)] for i in range(3)]
    k0 = [np.kron(np.eye(3)[[i]], np.array([[1.0, 2.0]])) for i in range(3)]
    _, ps = lyapunov_nash(a, bs, ms, rs, k0)
    x0 = np.array([1.0, 0.0, -0.5, 0.3, 0.2, -0.1])
    rows = report["iterations"][-1]["agents"]
    assert all(r["nash_value"] is not None for r in rows), rows
    for r in rows:
        assert r["nash_value"] == pytest.approx(x0 @ ps[r["agent"]] @ x0, rel=1e-9)


def test_an_lq_problem_without_a_nash_reference_says_why(
    double_ring_report, tmp_path, capsys, monkeypatch
):
    """When the coupled-Riccati iteration converges from no start, the report says so (and the
    column stays empty, never a number); with a Nash reference there is no note."""
    import json

    from optcoord.cli import main
    from optcoord.jobs.optimality import NO_NASH
    from optcoord.optimal.games.lq_games import NashResult
    from optcoord.optimal.oracles import references

    assert json.loads((double_ring_report / "report.json").read_text())["notes"] == []
    path = tmp_path / "ring.toml"
    path.write_text(DOUBLE_RING)

    def failed(lq, start, **_):
        return NashResult("not_stabilizable", False, "planted", (), (), 0, ())

    monkeypatch.setattr(references, "nash_equilibrium", failed)
    main(["optimality", str(path), "--out", str(tmp_path / "none")])
    report = json.loads((tmp_path / "none" / "report.json").read_text())
    assert report["notes"] == [NO_NASH]
    assert all(r["nash_value"] is None for it in report["iterations"] for r in it["agents"])
    assert NO_NASH in (tmp_path / "none" / "report.md").read_text()


def _rising(rise: float, residual: float):
    """Two iterates of the pinned integrator whose claimed value rises by ``rise`` * 0.64,
    with the evaluation's relative residual ``residual`` recorded at the second."""
    from optcoord.optimal.model_based.policy_iteration import IterationRecord, PIResult
    from optcoord.optimal.oracles.references import basis_data, problem_data
    from verify.optimality import compare_iterates as check

    basis = [make_basis("quadratic", 0, [], 1, pinned=1.0)]
    data, bases = problem_data(_pinned_integrator()), basis_data(basis)
    ref = {"best_response": 0.64, "status": "Solve_Succeeded", "best_response_tail": 0.0}
    thetas = [[[1.0]], [[1.0 + rise]]]
    comparison = check(data, bases, thetas, [[0.8]], [ref] * 2, horizon=30)
    records = tuple(
        IterationRecord((np.array(t[0]),), (1,), (1.0,), (0.0,), (), 0.0, (r,))
        for t, r in zip(thetas, (0.0, residual), strict=True)
    )
    result = PIResult("converged", True, "", (np.array(thetas[-1][0]),), 2, records, tuple(basis))
    return comparison, result


def test_the_theorem_3_sentence_tells_a_rise_within_the_evaluation_error_from_a_real_one():
    from optcoord.io.optimality_report import theorem3_note

    comparison, result = _rising(3e-8, 1e-6)
    assert not comparison.monotone.holds  # the checker's own tolerance is 1e-12 (1 + |V|)
    within = theorem3_note(comparison, result, game=False)
    # the rise 3e-8 * 0.64 = 1.9e-8 of the value 0.64: relative 3e-8, below the residual 1e-6
    assert "rose by 1.9e-08 (relative 3e-08)" in within and "within the evaluation" in within
    comparison, result = _rising(3e-8, 1e-9)
    beyond = theorem3_note(comparison, result, game=False)
    assert "closer than that (relative residual 1e-09), so the rise is real" in beyond
    assert "does not apply" in theorem3_note(comparison, result, game=True)
    comparison, result = _rising(-1e-3, 0.0)
    assert comparison.monotone.holds
    assert "does not apply" not in theorem3_note(comparison, result, game=True)
