"""verify.filippov: the common velocities of a tied group against an LP over every ordering
written here, and proof point (a) for every Filippov solution of a run."""

import itertools

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import linprog

from verify import filippov
from verify.filippov import check_tied_extremes, common_velocity_range
from verify.inputs import InvalidInput


def brute_force_range(gains, constant):
    """min and max of w with w 1 in the hull of the region fields, over all m! orderings."""
    a, e = np.asarray(gains, dtype=float), np.asarray(constant, dtype=float)
    m = e.size
    fields = []
    for order in itertools.permutations(range(m)):  # bottom first
        position = {agent: i for i, agent in enumerate(order)}
        f = e.copy()
        for l in range(m):
            for j in range(m):
                if l != j:
                    f[l] += a[l, j] * (1.0 if position[j] > position[l] else -1.0)
        fields.append(f)
    columns = np.array(fields).T
    ends = []
    for sense in (1.0, -1.0):
        count = columns.shape[1]
        a_eq = np.zeros((m + 1, count + 1))
        a_eq[:m, :count], a_eq[:m, count], a_eq[m, :count] = columns, -1.0, 1.0
        res = linprog(
            np.r_[np.zeros(count), sense],
            A_eq=a_eq,
            b_eq=np.r_[np.zeros(m), 1.0],
            bounds=[(0, None)] * count + [(None, None)],
            method="highs",
        )
        ends.append(None if res.status != 0 else float(res.x[-1]))
    return ends


def seed_2_instant():
    """The instant of the campaign run found by hand: agents 0, 2, 3, 4, 5, 6 tied at the
    minimum, agent 1 above; gains alpha[receiver, sender]."""
    alpha = np.zeros((7, 7))
    links = {(0, 6): 1.0, (2, 0): 0.5, (2, 3): 0.5, (3, 0): 4.05e-4, (3, 1): 4.05e-4,
             (3, 2): 4.05e-4, (4, 0): 1 / 3, (4, 2): 1 / 3, (4, 6): 1 / 3, (5, 3): 1 / 3,
             (5, 4): 1 / 3, (5, 6): 1 / 3, (6, 3): 0.5, (6, 4): 0.5}  # fmt: skip
    for (r, c), value in links.items():
        alpha[r, c] = value
    tied = [0, 2, 3, 4, 5, 6]
    return alpha[np.ix_(tied, tied)], alpha[tied, 1]  # agent 1 above: +alpha


def test_the_seed_2_instant_admits_common_velocities_of_both_signs():
    gains, constant = seed_2_instant()
    got = common_velocity_range(gains, constant)
    low, high = brute_force_range(gains, constant)
    assert got.decided and got.low == pytest.approx(low, abs=1e-12)
    assert got.high == pytest.approx(high, abs=1e-12)
    assert got.low == pytest.approx(-4.0467e-4, rel=1e-4) and got.high == pytest.approx(
        1.2140e-3, rel=1e-4
    )


def test_the_smallest_counterexample_is_a_directed_3_cycle_at_the_minimum():
    # 0 reads 2, 1 reads 0, 2 reads 1 (unit gains), all tied at the minimum; 0 also reads an
    # agent above with gain 0.1.  No pair or 2-agent group admits two common velocities.
    gains = [[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]]
    got = common_velocity_range(gains, [0.1, 0.0, 0.0])
    assert (got.low, got.high) == pytest.approx(tuple(brute_force_range(gains, [0.1, 0, 0])))
    assert got.low == pytest.approx(-0.3, abs=1e-12) and got.high == pytest.approx(11 / 30)
    for links in itertools.product([0.0, 1.0], repeat=2):  # every 2-agent group
        for pushed in (0, 1):
            e = np.zeros(2)
            e[pushed] = 0.1
            pair = common_velocity_range([[0, links[0]], [links[1], 0]], e)
            assert pair.low is None or pair.low >= -1e-12


@pytest.mark.parametrize("m", [4, 5, 6, 7])
def test_column_generation_matches_every_ordering(monkeypatch, m):
    monkeypatch.setattr(filippov, "MAX_ENUMERATED", 1)  # force column generation
    rng = np.random.default_rng(m)
    for _ in range(4 if m < 7 else 2):
        gains = rng.uniform(0, 1, (m, m)) * (rng.random((m, m)) < 0.5)
        np.fill_diagonal(gains, 0.0)
        constant = rng.normal(0, 0.3, m)
        got = common_velocity_range(gains, constant)
        low, high = brute_force_range(gains, constant)
        assert got.decided
        if low is None:
            assert got.low is None and got.high is None
        else:
            assert got.low == pytest.approx(low, abs=1e-9)
            assert got.high == pytest.approx(high, abs=1e-9)


def test_the_pricing_step_finds_the_best_ordering():
    rng = np.random.default_rng(0)
    for _ in range(40):
        m = int(rng.integers(2, 7))
        a = rng.uniform(0, 1, (m, m)) * (rng.random((m, m)) < 0.6)
        np.fill_diagonal(a, 0.0)
        y = rng.normal(size=m)
        value, order = filippov._best_order(a, y)
        best = max(y @ filippov._field(a, np.zeros(m), p) for p in itertools.permutations(range(m)))
        assert value == pytest.approx(best, abs=1e-12)
        assert y @ filippov._field(a, np.zeros(m), order) == pytest.approx(best, abs=1e-12)


def test_a_run_through_the_3_cycle_reports_the_proof_step_failing():
    from optcoord.consensus.gains import GainResult
    from optcoord.consensus.simulation import simulate_event_driven
    from optcoord.model.network import SwitchingSequence

    alpha = np.zeros((4, 4))
    alpha[0, 2] = alpha[1, 0] = alpha[2, 1] = alpha[3, 0] = 1.0
    alpha[0, 3] = 0.1
    seq = SwitchingSequence([(alpha > 0).astype(int) + np.eye(4, dtype=int)], 5.0)

    def rule(k, t, x, seen):
        return GainResult(
            "optimal", True, "fixed", k, t, alpha, np.zeros(4), np.zeros(4),
            np.zeros((4, 1), np.int8),
        )  # fmt: skip

    run = simulate_event_driven(seq, [0.0, 0.0, 0.0, 1.0], rule, horizon=0.5)
    verdict = check_tied_extremes(run.t, run.x, run.switch_times, list(run.alpha))
    assert not verdict.holds
    where = verdict.counterexample
    assert where["time"] == 0.0 and where["extreme"] == "minimum" and where["agents"] == [0, 1, 2]
    assert where["range"] == pytest.approx([-0.3, 11 / 30], abs=1e-9)
    assert where["simulated"] == 0.0  # the simulated solution keeps the minimum
    assert where["point"] == "point (a)" and "proof point (a) fails" in verdict.message
    # the range has inward velocities too, and the simulated solution moves nowhere
    assert (where["groups"], where["outward_some"], where["inward_none"]) == (1, 1, 0)
    assert (where["inward_some_not_every"], where["inward_simulated"]) == (1, 0)


def test_the_counts_of_a_run_whose_tied_extremes_all_behave():
    """One segment: agents 0, 1 tied at the minimum, mutual (gain 1), both pulled up by agent
    2 (gain 0.5): every common velocity is 0.5, inwards; agents 3, 4 tied at the maximum,
    mutual, hearing nobody below: their only common velocity is 0, and step (21) does not
    apply (nobody pulls them)."""
    alpha = np.zeros((5, 5))
    alpha[0, 1] = alpha[1, 0] = alpha[3, 4] = alpha[4, 3] = alpha[2, 0] = 1.0
    alpha[0, 2] = alpha[1, 2] = 0.5
    t = [0.0, 0.5]
    x = [[0.0, 0.0, 1.0, 2.0, 2.0], [0.25, 0.25, 0.5, 2.0, 2.0]]
    verdict = check_tied_extremes(t, x, [0.0], [alpha])
    assert verdict.holds, verdict.message
    assert verdict.witness == {
        "groups": 2,
        "inward_every": 1,
        "inward_some_not_every": 0,
        "inward_simulated": 1,
        "outward_some": 0,
        "inward_none": 0,
        "undecided": 0,
    }


def test_a_pulled_agent_held_by_a_tied_one_fails_step_21_for_every_solution():
    # agent 0 hears agent 2 above (0.1) and agent 1 beside it (1.0); agent 1 hears nobody, so
    # the pair's only common velocity is agent 1's, 0: agent 0 cannot rise as (21) says
    alpha = np.zeros((3, 3))
    alpha[0, 2], alpha[0, 1], alpha[2, 0] = 0.1, 1.0, 1.0
    verdict = check_tied_extremes([0.0, 0.5], [[0.0, 0.0, 1.0], [0.0, 0.0, 0.5]], [0.0], [alpha])
    assert not verdict.holds and verdict.counterexample["point"] == "step (21)"
    assert verdict.counterexample["range"] == pytest.approx([0.0, 0.0], abs=1e-12)
    assert (
        verdict.counterexample["inward_none"] == 1 and verdict.counterexample["outward_some"] == 0
    )
    assert "step (21) fails for every solution" in verdict.message


def reference_tied_groups(t, x, tk, alpha, tol):
    """The tied extreme groups by the definitions, slowly: at every segment start, in every
    coordinate not at consensus, the agents within tol of the maximum (minimum) that are linked
    to the extreme agent through links among themselves (breadth first over dense gains), with
    their gains, constant terms ``sum_{j outside} alpha_aj sgn(x_j - x_a)`` and velocities."""
    out = []
    for s in range(len(t) - 1):
        if not t[s + 1] > t[s]:
            continue
        held = [i for i in range(len(tk)) if tk[i] <= t[s]]
        if not held:
            continue  # before the first instant: no gains yet
        k = held[-1]
        a = alpha[k]
        for c in range(x.shape[2]):
            state = x[s, :, c]
            if state.max() - state.min() <= tol:
                continue
            velocity = (x[s + 1, :, c] - state) / (t[s + 1] - t[s])
            for side in (1.0, -1.0):
                extreme = state.max() if side > 0 else state.min()
                tied = [i for i in range(state.size) if abs(state[i] - extreme) <= tol]
                if len(tied) < 2:
                    continue
                start = max(tied, key=lambda i: side * state[i])
                group, frontier = {start}, [start]
                while frontier:
                    i = frontier.pop()
                    for j in tied:
                        if j not in group and (a[i, j] != 0 or a[j, i] != 0):
                            group.add(j)
                            frontier.append(j)
                if len(group) < 2:
                    continue
                members = sorted(group)
                constant = []
                for i in members:
                    total = 0.0
                    for j in range(state.size):
                        gap = state[j] - state[i]
                        if j not in group and abs(gap) > tol:
                            total += a[i, j] * np.sign(gap)
                    constant.append(total)
                place = {"time": t[s], "instant": k, "coordinate": c, "side": side}
                out.append((place, members, a[np.ix_(members, members)], constant, velocity))
    return out


@pytest.mark.parametrize("seed", range(12))
def test_the_tied_groups_are_those_of_the_definitions(seed):
    # states on a few levels, each agent off its level by less than the tie tolerance (so agents
    # tie at the extremes, and the extreme agent is not always the first of them), two
    # coordinates (the first at consensus at one sample), three instants of sparse random gains,
    # samples from before the first instant and a repeated sample time: every group, its place,
    # gains, constant terms and velocities as the slow reference finds them
    rng = np.random.default_rng(seed)
    n, samples = 7, 10
    t = np.sort(np.r_[-0.5, 0.0, rng.uniform(0.0, 3.0, samples - 3), 3.0])
    t[5] = t[4]  # a repeated time: no segment there
    x = rng.integers(-2, 3, (samples, n, 2)) + rng.uniform(0.0, 1e-12, (samples, n, 2))
    x[3, :, 0] = 1.0
    tk = np.array([0.0, 1.0, 2.0])
    alpha = [rng.uniform(0.1, 1.0, (n, n)) * (rng.random((n, n)) < 0.3) for _ in tk]
    for a in alpha:
        np.fill_diagonal(a, 0.0)
    tol = 1e-11 * (1.0 + float(np.abs(x).max()))
    got = list(filippov._tied_extreme_groups(t, x, tk, [sp.csr_array(a) for a in alpha], tol))
    want = reference_tied_groups(t, x, tk, alpha, tol)
    assert len(got) == len(want) and len(want) > 3
    for (place, group, sub, constant, velocity), (w_place, w_group, w_sub, w_constant, w_v) in zip(
        got, want, strict=True
    ):
        assert place == w_place and group.tolist() == w_group
        np.testing.assert_array_equal(sub, w_sub)
        np.testing.assert_allclose(constant, w_constant, rtol=0, atol=1e-12)
        np.testing.assert_allclose(velocity, w_v, rtol=0, atol=1e-12)


def test_column_generation_sees_the_slack_of_the_first_member():
    # two unlinked agents with constant terms 0 and 1: no common velocity.  At the largest w
    # (w = 1) only agent 0's elastic slack is nonzero, the first of the restricted problem's
    a, e = np.zeros((2, 2)), np.array([0.0, 1.0])
    assert filippov._extreme(filippov._Hull(a, e), -1.0) is None
    assert filippov._extreme(filippov._Hull(a, e), 1.0) is None


def test_the_edge_cases_of_a_group_range(monkeypatch):
    one = common_velocity_range([[5.0]], [0.25])  # one agent: its own constant term
    assert (one.members, one.low, one.high, one.decided) == ((0,), 0.25, 0.25, True)
    assert one.message == "one agent"
    big = filippov.MAX_GROUP + 1
    too_big = common_velocity_range(np.zeros((big, big)), np.zeros(big))
    assert (too_big.low, too_big.high, too_big.decided) == (None, None, False)
    assert too_big.members == tuple(range(big)) and "above MAX_GROUP" in too_big.message
    apart = common_velocity_range(np.zeros((2, 2)), [0.0, 1.0])  # unlinked, pushed apart
    assert (apart.members, apart.low, apart.high, apart.decided) == ((0, 1), None, None, True)
    assert apart.message == "no common velocity: the group splits"
    pair = common_velocity_range([[7.0, 1.0], [1.0, -3.0]], [0.5, 0.5])  # the diagonal ignored
    assert (pair.members, pair.decided) == ((0, 1), True)
    assert (pair.low, pair.high) == pytest.approx((0.5, 0.5), abs=1e-12)
    assert pair.message == "common velocities [0.5, 0.5]"
    for gains, constant in (([[0.0, np.nan], [1.0, 0.0]], [0.0, 0.0]),
                            ([[0.0, 1.0], [1.0, 0.0]], [0.0, np.inf]),
                            ([[0.0, 1.0, 0.0]], [0.0, 0.0])):  # fmt: skip
        with pytest.raises(InvalidInput, match="gains, constant: expected finite"):
            common_velocity_range(gains, constant)
    monkeypatch.setattr(filippov, "MAX_ENUMERATED", 1)
    monkeypatch.setattr(filippov, "MAX_ROUNDS", 0)
    stuck = common_velocity_range([[0.0, 1.0], [1.0, 0.0]], [0.5, 0.5])
    assert (stuck.low, stuck.high, stuck.decided) == (None, None, False)
    assert stuck.members == (0, 1) and stuck.message == "not decided in 0 rounds"


def test_a_group_of_max_group_members_is_decided(monkeypatch):
    monkeypatch.setattr(filippov, "MAX_GROUP", 3)
    gains = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]
    assert common_velocity_range(gains, [0.0, 0.0, 0.0]).decided
    assert not common_velocity_range(np.zeros((4, 4)), np.zeros(4)).decided
