"""Discontinuous cooperative control (report Sec. 4.2): the bounds of Theorems 1 and 2
(:mod:`~optcoord.consensus.bounds`), their allocation over links in closed form or as cvxpy DPP
linear programs (:mod:`~optcoord.consensus.allocation`), the gain synthesis
(:mod:`~optcoord.consensus.gains`), exact event-driven simulation of the sign law
(:mod:`~optcoord.consensus.simulation`) and its sliding convention at contacts
(:mod:`~optcoord.consensus.contacts`).

May import :mod:`optcoord.model` and :mod:`optcoord.errors`; never :mod:`optcoord.optimal`,
the layers above, or :mod:`verify`.
"""

from optcoord._exports import lazy_exports

_MODULES = {
    "bounds": ("CASES", "THEOREMS", "link_bounds", "snap_ties", "theorem_bounds"),
    "gain_result": ("GainResult", "STATUSES"),
    "gain_settings": ("GainSettings", "METHODS"),
    "gains": ("GainSynthesizer", "OBJECTIVES"),
    "simulation": (
        "SIM_STATUSES",
        "simulate_event_driven",
        "simulate_fixed_step",
        "simulate_linear_consensus",
    ),
    "trajectory": ("Trajectory", "interpolate"),
}

__getattr__, __dir__, __all__ = lazy_exports("optcoord.consensus", _MODULES)
