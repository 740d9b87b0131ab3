"""optcoord: design and verification of multiagent coordination controllers.

The designs of the technical report "Multiagent task coordination using a distributed
optimization approach", as a library.  The layers, from the bottom (each imports only those
below it; ``docs/architecture.md`` draws them):

* :mod:`optcoord.model`: networks, switching sequences, agents, expressions, problems;
* :mod:`optcoord.consensus` (Theorems 1-2) and :mod:`optcoord.optimal` (Sec. 5): the algorithms;
* :mod:`optcoord.apps`: adaptive tracking, formation, coverage;
* :mod:`optcoord.io`: problem files, run directories, reports, figures;
* :mod:`optcoord.jobs`: one module per command; :mod:`optcoord.cli`, the command line.

The checkers live in the sibling package :mod:`verify`, which imports nothing of optcoord.
The names below are what a script needs; each is imported on first use, so ``import optcoord``
stays light.

Examples
--------
>>> import optcoord
>>> seq = optcoord.SwitchingSequence([[[1, 0], [1, 1]]], 0.1, periodic=True)
>>> seq.n_agents
2
"""

from optcoord._exports import lazy_exports
from optcoord._version import __version__
from optcoord.errors import DimensionError, ExpressionError, OptcoordError, SpecError, TopologyError

_MODULES = {
    "consensus.gains": ("GainSettings", "GainSynthesizer"),
    "consensus.simulation": ("simulate_event_driven", "simulate_fixed_step"),
    "io.optimality_report": ("write_report",),
    "io.problem_file": ("load_problem", "problem_from_dict"),
    "jobs.optimality": ("run_optimality",),
    "model.agents": ("AgentModel", "preset"),
    "model.network": ("SwitchingSequence", "Topology", "pinning", "range_topology", "union"),
    "model.problem": ("MultiagentProblem",),
    "optimal.bases": ("make_basis",),
    "optimal.from_data.qlearning": ("q_policy_iteration", "td_q_learning"),
    "optimal.model_based.pi_settings": ("PISettings",),
    "optimal.model_based.policy_iteration": ("policy_iteration",),
    "optimal.network_ocp": ("NetworkOCP",),
}

__getattr__, __dir__, _lazy = lazy_exports("optcoord", _MODULES)

__all__ = [
    "DimensionError",
    "ExpressionError",
    "OptcoordError",
    "SpecError",
    "TopologyError",
    "__version__",
    *_lazy,
]
