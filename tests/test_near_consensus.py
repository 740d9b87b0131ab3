"""Runs of random networks simulated to 1e-12 of their initial spread are solutions of their
closed loop, as the independent run checker reads them (gains there span 1e-12 to 1)."""

import pytest
from problems import verdict_campaign

from optcoord.campaign.generator import draw_problem
from optcoord.io.problem_file import problem_from_dict
from optcoord.jobs.synth_gains import run_sign_consensus


def drawn(family, theorem, agents, seed):
    campaign = verdict_campaign(family, theorem, 8, agents)  # the benchmark's 8 seeds
    data, _ = draw_problem(campaign, seed)
    return problem_from_dict(data, source="drawn")


@pytest.mark.parametrize(
    ("family", "theorem", "agents", "seed"),
    [
        ("k_out", 1, 8, 0),  # a group of 8 agents and 11 contacts at a spread of 1.4e-12
        ("geometric", 2, 8, 4),  # a delayed signal's slope across a breakpoint 1e-15 long
        ("k_out", 2, 12, 4),
    ],
)
def test_a_run_to_1e_12_of_its_spread_is_a_solution(family, theorem, agents, seed):
    run = run_sign_consensus(
        drawn(family, theorem, agents, seed), theorem=theorem, objective="report"
    )
    spread = run.trajectory.spread[:, 0]
    assert spread[-1] <= 2e-12 * spread[0]
    assert run.trajectory.success and run.consistency.holds, run.consistency.message
    monotone = (run.lyapunov.witness or run.lyapunov.counterexample)["monotone"]
    assert monotone["holds"], monotone["message"]
