"""Models: sensing/communication networks and switching sequences (report (6)), agent models
(CasADi, from expression strings), the whitelisting expression parser, and
:class:`~optcoord.model.problem.MultiagentProblem`, what a problem file describes.

Imports only :mod:`optcoord.errors`; every other layer builds on this one.
"""

from optcoord._exports import lazy_exports

_TABLE = {
    "AgentModel": "agents",
    "Cost": "problem",
    "DiscreteAgentModel": "agents",
    "Expression": "expressions",
    "MultiagentProblem": "problem",
    "PRESETS": "agents",
    "SwitchingSequence": "network",
    "Topology": "network",
    "as_topology": "network",
    "delay_matrix": "network",
    "parse_expression": "expressions",
    "pinning": "network",
    "preset": "agents",
    "range_topology": "network",
    "union": "network",
}

__all__ = sorted(_TABLE)
__getattr__, __dir__ = lazy_exports("optcoord.model", _TABLE)
