"""Input and output: problem files (TOML/JSON, validated, nothing executed), the run-directory
contract, outputs written whole or not at all, the optimality report (HTML/MD/JSON), figures
and the shipped examples.

May import :mod:`optcoord.model`, :mod:`optcoord.consensus`, :mod:`optcoord.optimal`,
:mod:`optcoord.apps` and :mod:`verify` (to write verdicts); never :mod:`optcoord.jobs`.
"""

from optcoord._exports import lazy_exports

_TABLE = {
    "RunData": "run_directory",
    "example_path": "examples",
    "load_problem": "problem_file",
    "problem_from_dict": "problem_file",
    "read_run": "run_directory",
    "staged_directory": "staged_output",
    "write_json": "staged_output",
    "write_report": "optimality_report",
}

__all__ = sorted(_TABLE)
__getattr__, __dir__ = lazy_exports("optcoord.io", _TABLE)
