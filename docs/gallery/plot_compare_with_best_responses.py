"""
How close is a learned policy to optimal?
=========================================

Multiagent policy iteration returns, for each agent, value weights that *claim* a cost.  A
claim is only as good as its check: :func:`~optcoord.jobs.optimality.run_optimality` takes each
iterate, lets every agent in turn play its **best response** to the others' current policies
(a CasADi direct-collocation solve with IPOPT, beside the Riccati solution when the agents are
linear), and reports the gap between the cost the agent actually gets and the best it could
get.  At a Nash equilibrium every gap is zero.

Two shipped problems: a graphical game on a pinned network, where each agent's value lies in
its basis and policy iteration reaches the equilibrium; and the report's ring of three single
integrators (Sec. 5.1.3), where an agent's value depends on a state its neighbourhood basis
does not hold - the gaps stay at about 1e-3 and the verdict says so.
"""

import matplotlib.pyplot as plt

from optcoord.io.examples import example_path
from optcoord.io.problem_file import load_problem
from optcoord.jobs.optimality import run_optimality


def compare(name):
    result, comparison, _, _ = run_optimality(load_problem(example_path(name)))
    print(f"{name}: {result.status}; {comparison.nash_gap.message}")
    return comparison


game = compare("graphical_game_pinned.toml")
ring = compare("report_mpi_ring.toml")

# %%
# The last iterate, agent by agent: the collocation best response agrees with the Riccati
# one, and the gap is what the verdict judges.
for label, comparison in (("pinned game", game), ("report ring", ring)):
    for row in comparison.iteration(comparison.rows[-1].iteration):
        print(
            f"{label} agent {row.agent}: actual {row.actual:.6f}  best response "
            f"{row.best_response:.6f} (Riccati {row.riccati_best_response:.6f})  "
            f"gap {row.gap:.1e} [{row.status}]"
        )
assert game.nash_gap.holds and not ring.nash_gap.holds

# %%
# The gap of every agent, iterate by iterate.
fig, axes = plt.subplots(1, 2, figsize=(8.5, 3.4), sharey=True)
panels = (("pinned graphical game", game), ("report ring", ring))
for ax, (label, comparison) in zip(axes, panels, strict=True):
    for agent in sorted({r.agent for r in comparison.rows}):
        rows = [r for r in comparison.rows if r.agent == agent]
        ax.semilogy(
            [r.iteration for r in rows],
            [max(abs(r.gap), 1e-16) for r in rows],
            marker=".",
            label=f"agent {agent}",
        )
    ax.set_title(f"{label}: Nash gap {'holds' if comparison.nash_gap.holds else 'fails'}")
    ax.set_xlabel("policy iteration")
axes[0].set_ylabel("actual cost - best response")
axes[0].legend(fontsize=8)
fig.tight_layout()
