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

_TABLE = {
    "CASES": "bounds",
    "GainResult": "gain_result",
    "GainSettings": "gain_settings",
    "GainSynthesizer": "gains",
    "METHODS": "gain_settings",
    "OBJECTIVES": "gains",
    "SIM_STATUSES": "simulation",
    "STATUSES": "gain_result",
    "THEOREMS": "bounds",
    "Trajectory": "trajectory",
    "interpolate": "trajectory",
    "link_bounds": "bounds",
    "simulate_event_driven": "simulation",
    "simulate_fixed_step": "simulation",
    "simulate_linear_consensus": "simulation",
    "snap_ties": "bounds",
    "theorem_bounds": "bounds",
}

__all__ = sorted(_TABLE)
__getattr__, __dir__ = lazy_exports("optcoord.consensus", _TABLE)
