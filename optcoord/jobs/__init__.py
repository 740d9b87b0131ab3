"""One module per command: read the inputs, run the layers below, call :mod:`verify`, write the
outputs.  ``synth_gains`` (``optcoord synth gains``), ``check_gains``, ``pi``, ``optimality``.
The demo and ``optcoord study`` run the studies and live in :mod:`studies`.

May import every layer below and :mod:`verify`; never :mod:`studies` or :mod:`optcoord.cli`.
"""

from optcoord._exports import lazy_exports

_TABLE = {
    "check_run": "check_gains",
    "run_optimality": "optimality",
    "run_pi": "pi",
    "run_sign_consensus": "synth_gains",
    "verify_trajectory": "synth_gains",
    "write_pi": "pi",
    "write_run": "synth_gains",
}

__all__ = sorted(_TABLE)
__getattr__, __dir__ = lazy_exports("optcoord.jobs", _TABLE)
