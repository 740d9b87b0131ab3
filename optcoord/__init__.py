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

_TABLE = {
    # networks and problems
    "SwitchingSequence": "model.network",
    "Topology": "model.network",
    "pinning": "model.network",
    "range_topology": "model.network",
    "union": "model.network",
    "AgentModel": "model.agents",
    "preset": "model.agents",
    "MultiagentProblem": "model.problem",
    "load_problem": "io.problem_file",
    "problem_from_dict": "io.problem_file",
    # synthesis and simulation (Theorems 1-2)
    "GainSettings": "consensus.gains",
    "GainSynthesizer": "consensus.gains",
    "simulate_event_driven": "consensus.simulation",
    "simulate_fixed_step": "consensus.simulation",
    # learning (Sec. 5)
    "NetworkOCP": "optimal.network_ocp",
    "make_basis": "optimal.bases",
    "PISettings": "optimal.pi_settings",
    "policy_iteration": "optimal.policy_iteration",
    "q_policy_iteration": "optimal.qlearning",
    "td_q_learning": "optimal.qlearning",
    # reports
    "run_optimality": "jobs.optimality",
    "write_report": "io.optimality_report",
}

__all__ = [
    "DimensionError",
    "ExpressionError",
    "OptcoordError",
    "SpecError",
    "TopologyError",
    "__version__",
    *sorted(_TABLE),
]
__getattr__, __dir__ = lazy_exports("optcoord", _TABLE)
