"""One module per command: read the inputs, run the layers below, call :mod:`verify`, write the
outputs.  Each command's job follows one contract (:mod:`optcoord.jobs.contract`: prepare, run,
write, summary) and is found by name in :data:`~optcoord.jobs.registry.JOBS`:
``check_completeness``, ``synth_gains``, ``check_gains``, ``pi``, ``optimality``, ``record``.
The demo and ``optcoord study`` run the studies and live in :mod:`studies`.

May import every layer below and :mod:`verify`; never :mod:`studies` or :mod:`optcoord.cli`.
"""

from optcoord._exports import lazy_exports

_MODULES = {
    "check_gains": ("check_run",),
    "contract": ("Outcome",),
    "optimality": ("run_optimality",),
    "pi": ("run_pi", "write_pi"),
    "registry": ("JOBS",),
    "synth_gains": ("run_sign_consensus", "verify_trajectory", "write_run"),
}

__getattr__, __dir__, __all__ = lazy_exports("optcoord.jobs", _MODULES)
