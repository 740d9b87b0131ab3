"""Robotarium experiments from formation and coverage files (docs/robotarium.md): the arena
(``arena``), a design placed in it (``designs``), the generated ``main.py`` (``scripts``), and
writing and simulating an experiment (``experiment``).

May import every layer up to :mod:`optcoord.jobs` (it runs the formation and coverage jobs for
its reference); never :mod:`optcoord.campaign` or the layers above.
"""

from optcoord._exports import lazy_exports

_MODULES = {
    "designs": ("RobotDesign", "coverage_design", "formation_design"),
    "experiment": ("Experiment", "experiment", "simulate", "write_experiment"),
}

__getattr__, __dir__, __all__ = lazy_exports("optcoord.robotarium", _MODULES)
