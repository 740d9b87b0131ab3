"""Every status constant is reached (STYLE 14): one small scenario per status, and a meta-test
that each closed vocabulary of statuses has a scenario for every member and nothing else."""

import numpy as np
import pytest
from problems import SEQUENCE_5

from optcoord.apps.adaptive import ADAPTIVE_STATUSES
from optcoord.apps.coverage import DEPLOY_STATUSES
from optcoord.apps.formation import CHAINED_STATUSES
from optcoord.consensus.gains import STATUSES as GAIN_STATUSES
from optcoord.consensus.simulation import SIM_STATUSES
from optcoord.model.network import SwitchingSequence
from optcoord.optimal.from_data.qlearning import Q_STATUSES
from optcoord.optimal.model_based.policy_iteration import PI_STATUSES
from optcoord.optimal.oracles.lq_oracles import LQ_STATUSES

RING3 = SEQUENCE_5
X0 = [0.01, -0.01, 0.1]
SQUARE = [[0, 0], [4, 0], [4, 4], [0, 4]]


# --- gains and the hybrid simulation ---------------------------------------------------------


def _rough_lp(monkeypatch):
    """Plant cvxpy's ``optimal_inaccurate`` on every LP solve (same values)."""
    from optcoord.consensus.link_lp import LinkLP

    original = LinkLP.solve
    monkeypatch.setattr(
        LinkLP, "solve", lambda self, *a: (original(self, *a)[0], "optimal_inaccurate")
    )


def _gains(monkeypatch, status):
    import cvxpy as cp

    from optcoord.consensus.gains import GainSettings, GainSynthesizer

    seq = SwitchingSequence([[[1, 1], [0, 1]]], 0.1, periodic=True)
    settings = GainSettings(method="lp", link_lower=5.0 if status == "infeasible" else 0.0)
    if status == "inaccurate":
        _rough_lp(monkeypatch)
    if status == "solver_error":

        def fail(self, *a, **k):
            raise cp.error.SolverError("planted")

        monkeypatch.setattr(cp.Problem, "solve", fail)
    return GainSynthesizer(seq, settings=settings).synthesize(0, 0.0, [0.0, 0.2])


def _simulation(monkeypatch, status):
    from optcoord.consensus.gains import GainSettings, GainSynthesizer
    from optcoord.consensus.simulation import simulate_event_driven

    seq = SwitchingSequence(RING3, 0.1, periodic=True)
    options = {
        "gain_failed": {"link_lower": 10.0},
        "inaccurate": {"method": "lp"},
        "event_limit": {"objective": "standard"},  # (11) slides: many events per interval
    }
    if status == "inaccurate":
        _rough_lp(monkeypatch)
    synth = GainSynthesizer(seq, settings=GainSettings(**options.get(status, {})))
    limit = 5 if status == "event_limit" else 100_000
    return simulate_event_driven(seq, X0, synth, horizon=1.0, max_events=limit)


# --- optimal control -------------------------------------------------------------------------


def _lq(status):
    from optcoord.optimal.oracles.lq_oracles import LQNetwork, best_response, kleinman

    if status == "not_stabilizable":  # x' = x with no input: the disagreement grows, unreached
        net = LQNetwork.build([[[1.0]]] * 2, [[[0.0]]] * 2, [[1, 1], [1, 1]], q=1.0, r=1.0)
        return best_response(net, 0, [np.zeros((1, 2))] * 2)
    start = [[0.5]] if status == "unstable" else [[3.0]]  # 1 - 0.5 > 0 destabilises
    return kleinman(
        [[1.0]],
        [[1.0]],
        [[1.0]],
        [[1.0]],
        start,
        max_iterations=1 if status == "max_iterations" else 50,
    )


def _pi(status):
    import sympy

    from optcoord.model.agents import AgentModel, preset
    from optcoord.optimal.bases import Basis, make_basis
    from optcoord.optimal.model_based.policy_iteration import PISettings, policy_iteration
    from optcoord.optimal.network_ocp import NetworkOCP

    one = NetworkOCP.build([preset("single_integrator")], [[1]], pinning=[1.0])
    quad = [make_basis("quadratic", 0, [], 1, pinned=1.0)]
    if status == "final_not_admissible":
        ocp = NetworkOCP.build([AgentModel.linear([[1.0]], [[1.0]])], [[1]], pinning=[1.0])
        b0 = quad[0]
        x, lead = (sympy.Symbol(v[0], real=True) for v in b0.variables)
        quartic = [Basis(0, b0.variables, ((x - lead) ** 4,), "quartic", 1)]
        return policy_iteration(
            ocp, quartic, [lambda x: -2 * x[0]], settings=PISettings(samples=50, max_iterations=60)
        )
    if status == "evaluation_inaccurate":  # the one-node basis cannot represent V on the ring
        ring = NetworkOCP.build(
            [preset("single_integrator")] * 3, np.array([[1, 1, 0], [0, 1, 1], [1, 0, 1]]), r=0.25
        )
        bases = [make_basis("report", i, ring.neighbours(i), 1) for i in range(3)]
        return policy_iteration(
            ring,
            bases,
            [lambda x, i=i: -(x[i] - x[(i + 1) % 3]) for i in range(3)],
            settings=PISettings(samples=60),
        )
    if status == "non_finite":  # finite at the leader, overflowing at the sample states
        steep = AgentModel.from_strings(["x"], ["u"], ["-x + 1e-90*exp(1000*x)"], [["1"]])
        ocp = NetworkOCP.build([steep], [[1]], pinning=[1.0])
        return policy_iteration(ocp, quad, [lambda x: -x[0]], settings=PISettings(samples=20))
    settings = {
        "converged": PISettings(samples=20),
        "max_iterations": PISettings(samples=20, max_iterations=1),
        "not_admissible": PISettings(samples=20),
        "excitation_lost": PISettings(method="data", samples=1, rank_tolerance=0.5),
        "stalled": PISettings(
            method="data", update="kaczmarz", samples=20, epsilon=1e-2, max_sweeps=2
        ),
    }[status]
    gain = 1.0 if status == "not_admissible" else -1.0  # u = +x is not admissible
    if status == "excitation_lost":
        quad = [make_basis("quadratic", 0, [], 1, pinned=1.0)]
        quad = [Basis(0, quad[0].variables, quad[0].expressions * 2, "twice", 1)]  # rank 1 < 2
    return policy_iteration(one, quad, [lambda x: gain * x[0]], settings=settings)


def _q(status):
    from optcoord.model.agents import preset
    from optcoord.optimal.from_data.qlearning import make_q_basis, q_policy_iteration, td_q_learning
    from optcoord.optimal.network_ocp import NetworkOCP

    ocp = NetworkOCP.build([preset("single_integrator")], [[1]], pinning=[1.0])
    basis = [make_q_basis("quadratic", ocp, 0)]
    start = [np.array([1.0, 0.0, 2.0])]
    if status in ("converged", "max_iterations"):
        return q_policy_iteration(
            ocp,
            basis,
            start,
            step=0.1,
            gamma=0.9,
            samples=20,
            max_iterations=1 if status == "max_iterations" else 50,
        )
    alpha = 1e3 if status == "diverged" else 0.01  # a huge step size blows the TD rule up
    result, _, _ = td_q_learning(
        ocp, basis, np.array([1.0]), step=0.1, steps=200, gamma=0.9, alpha=alpha, initial=start
    )
    return result


# --- applications ------------------------------------------------------------------------------


def _deploy(status):
    from optcoord.apps.coverage import deploy_chained, deploy_gradient
    from optcoord.apps.coverage_geometry import ConvexPolygon

    square = ConvexPolygon(SQUARE)
    if status == "singular":
        return deploy_chained(square, np.array([[1.0, 1.0, 2.0], [2.0, 2.0, 0.0]]))
    if status == "collision":  # two robots whose off-centre points coincide
        return deploy_gradient(square, np.array([[1.0, 1.0, 0.0], [1.2, 1.0, np.pi]]))
    poses = np.array([[1.0, 1.0, 0.0], [3.0, 3.0, 1.0]])
    return deploy_gradient(square, poses, max_steps=2 if status == "max_steps" else 2000)


def _chained(status):
    from optcoord.apps.formation import chained_formation

    full = [[1, 1, 1], [1, 1, 1], [1, 1, 1]]
    heading = np.pi / 2 - 1e-4 if status == "singular" else 0.0  # tan(theta) blows up there
    return chained_formation(
        SwitchingSequence([full], 0.1, periodic=True),
        lambda t: [0.1 * t, 0.0, 0.0],
        0.1,
        [True, False, False],
        [[0, 0], [-1, 0], [-2, 0]],
        [[0, 0, heading], [-1, 0.5, 0], [-2, -0.5, 0]],
        horizon=5.0,
    )


def _adaptive(monkeypatch, status):
    import optcoord.apps.adaptive as adaptive
    from studies.adaptive_tracking import example

    if status == "failed":  # the integrator gives up: a status, not a number
        real = adaptive.solve_ivp

        def fail(*a, **k):
            sol = real(*a, **k)
            sol.success, sol.message = False, "planted integrator failure"
            return sol

        monkeypatch.setattr(adaptive, "solve_ivp", fail)
    return example().simulate([1.0, -1.0, 0.5], 0.0, horizon=1.0, points=11)


FAMILIES = {
    "gains": (GAIN_STATUSES, lambda mp, s: _gains(mp, s)),
    "simulation": (SIM_STATUSES, lambda mp, s: _simulation(mp, s)),
    "lq": (LQ_STATUSES, lambda mp, s: _lq(s)),
    "policy_iteration": (PI_STATUSES, lambda mp, s: _pi(s)),
    "q_learning": (Q_STATUSES, lambda mp, s: _q(s)),
    "deployment": (DEPLOY_STATUSES, lambda mp, s: _deploy(s)),
    "chained_formation": (CHAINED_STATUSES, lambda mp, s: _chained(s)),
    "adaptive": (ADAPTIVE_STATUSES, lambda mp, s: _adaptive(mp, s)),
}
CASES = [(family, status) for family, (names, _) in FAMILIES.items() for status in names]


@pytest.mark.parametrize(("family", "status"), CASES, ids=[f"{f}-{s}" for f, s in CASES])
def test_every_status_is_reached(family, status, monkeypatch):
    result = FAMILIES[family][1](monkeypatch, status)
    assert result.status == status, result.message
    assert result.success == (status in ("optimal", "completed", "converged")), result.message
    assert result.message


def test_the_status_vocabularies_are_closed_and_listed():
    import optcoord.optimal.oracles.collocation as collocation

    # every vocabulary above is a module constant; collocation's statuses are IPOPT's own
    # (only Solve_Succeeded counts, tested in test_collocation.py)
    assert all(
        isinstance(names, tuple) and len(set(names)) == len(names) for names, _ in FAMILIES.values()
    )
    assert not hasattr(collocation, "STATUSES")
