"""Instant start: the commands that need no solver import none.

`optcoord --version`, `--help` and `check completeness` on a small file must not import cvxpy,
casadi, matplotlib or sympy (the heavy libraries are imported by the modules that use them, on
first use).  Checked in a fresh interpreter; the time itself is measured by
benchmarks/startup.py, never asserted here."""

import json
import subprocess
import sys

import pytest

from optcoord.io.examples import example_path

HEAVY = ("cvxpy", "casadi", "matplotlib", "sympy", "dask", "pyarrow")

SCRIPT = """
import contextlib, io, json, sys
from optcoord.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):
    main(json.loads(sys.argv[1]))
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in json.loads(sys.argv[2]))))
"""


@pytest.mark.parametrize(
    "argv",
    [
        ["--version"],
        ["--help"],
        ["check", "completeness", str(example_path("report_sequence_7.toml"))],
    ],
    ids=["version", "help", "check-completeness"],
)
def test_light_commands_import_no_heavy_library(argv):
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT, json.dumps(argv), json.dumps(HEAVY)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    assert json.loads(done.stdout.strip().splitlines()[-1]) == []


def test_help_shows_the_defaults_and_the_exit_status_legend(capsys):
    from optcoord.cli import main

    with pytest.raises(SystemExit) as done:
        main(["pi", "--help"])
    assert done.value.code == 0
    text = " ".join(capsys.readouterr().out.split())  # the wrapping depends on the terminal
    assert "(default: quadratic)" in text and "(default: off-policy)" in text
    assert "exit status:" in text and "2 unusable input" in text
    assert "(default: None)" not in text and "(default: False)" not in text
