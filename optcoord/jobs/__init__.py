"""One module per command: read the inputs, run the layers below, call :mod:`verify`, write the
outputs.  Each command's job follows one contract (:mod:`optcoord.jobs.contract`: prepare, run,
write, summary) and is found by name in :data:`~optcoord.jobs.registry.JOBS`:
``check_completeness``, ``synth_gains``, ``check_gains``, ``pi``, ``optimality``, ``record``.
The demo and ``optcoord study`` run the studies and live in :mod:`studies`.

May import every layer below and :mod:`verify`; never :mod:`studies` or :mod:`optcoord.cli`.
"""

from optcoord._exports import lazy_exports

_TABLE = {
    "JOBS": "registry",
    "Outcome": "contract",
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
