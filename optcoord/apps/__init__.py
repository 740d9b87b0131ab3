"""Applications of the report's designs: adaptive consensus tracking (Sec. 5.3, Theorem 4),
formation control of unicycles (Sec. 6.1: the linearised sign law; chained form with
distributed observers, Theorem 5) and Voronoi coverage control with a limited communication
range (Sec. 6.2).

May import :mod:`optcoord.model`, :mod:`optcoord.consensus`, :mod:`optcoord.optimal` and
:mod:`optcoord.errors`; never :mod:`optcoord.io`, the layers above, or :mod:`verify`.
"""

from optcoord._exports import lazy_exports

_MODULES = {
    "adaptive": ("AdaptiveTracking",),
    "coverage": ("deploy_chained", "deploy_gradient"),
    "coverage_geometry": ("ConvexPolygon", "coverage_cost", "voronoi_cells"),
    "formation": ("MovingFrame", "chained_formation", "observer_gains", "sign_formation"),
}

__getattr__, __dir__, __all__ = lazy_exports("optcoord.apps", _MODULES)
