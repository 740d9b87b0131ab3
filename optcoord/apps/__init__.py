"""Applications of the report's designs: adaptive consensus tracking (Sec. 5.3, Theorem 4),
formation control of unicycles (Sec. 6.1: the linearised sign law; chained form with
distributed observers, Theorem 5) and Voronoi coverage control with a limited communication
range (Sec. 6.2).

May import :mod:`optcoord.model`, :mod:`optcoord.consensus`, :mod:`optcoord.optimal` and
:mod:`optcoord.errors`; never :mod:`optcoord.io`, the layers above, or :mod:`verify`.
"""

from optcoord._exports import lazy_exports

_TABLE = {
    "AdaptiveTracking": "adaptive",
    "ConvexPolygon": "coverage_geometry",
    "MovingFrame": "formation",
    "chained_formation": "formation",
    "coverage_cost": "coverage_geometry",
    "deploy_chained": "coverage",
    "deploy_gradient": "coverage",
    "observer_gains": "formation",
    "sign_formation": "formation",
    "voronoi_cells": "coverage_geometry",
}

__all__ = sorted(_TABLE)
__getattr__, __dir__ = lazy_exports("optcoord.apps", _TABLE)
