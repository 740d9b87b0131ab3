"""Models: sensing/communication networks and switching sequences (report (6)), agent models
(CasADi, from expression strings), the whitelisting expression parser, and
:class:`~optcoord.model.problem.MultiagentProblem`, what a problem file describes.

Imports only :mod:`optcoord.errors`; every other layer builds on this one.
"""

from optcoord._exports import lazy_exports

_MODULES = {
    "agents": ("AgentModel", "DiscreteAgentModel", "PRESETS", "preset"),
    "expressions": ("Expression", "parse_expression"),
    "network": (
        "SwitchingSequence",
        "Topology",
        "as_topology",
        "delay_matrix",
        "pinning",
        "range_topology",
        "union",
    ),
    "problem": ("Cost", "MultiagentProblem"),
}

__getattr__, __dir__, __all__ = lazy_exports("optcoord.model", _MODULES)
