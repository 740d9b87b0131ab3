"""Input and output: problem files (TOML/JSON, validated, nothing executed), the run-directory
contract, outputs written whole or not at all, the optimality report (HTML/MD/JSON), figures
and the shipped examples.

May import :mod:`optcoord.model`, :mod:`optcoord.consensus`, :mod:`optcoord.optimal`,
:mod:`optcoord.apps` and :mod:`verify` (to write verdicts); never :mod:`optcoord.jobs`.
"""

from optcoord._exports import lazy_exports

_MODULES = {
    "examples": ("example_path",),
    "optimality_report": ("write_report",),
    "problem_file": ("load_problem", "problem_from_dict"),
    "run_directory": ("RunData", "read_run"),
    "staged_output": ("staged_directory", "write_json"),
}

__getattr__, __dir__, __all__ = lazy_exports("optcoord.io", _MODULES)
