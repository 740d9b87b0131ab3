"""The ``optcoord`` executable: :func:`optcoord.cli.main` with the signals handled from the
first instant.

Starting the command imports numpy, scipy and the solvers, a second or two in which Python's own
SIGINT handler would print a ``KeyboardInterrupt`` traceback.  :func:`main` installs
:mod:`optcoord.interrupts`'s handlers before importing anything heavy, so an interrupt during
start-up is the same one line and exit 130 (or 143) as during the run (also when the signal
surfaced as a library's own error, such as numpy's ``ImportError`` of an interrupted import),
and once the command has returned its status is kept: the signals are ignored while the process
exits.  What remains is the interpreter's own start, the few tens of milliseconds before this
module runs, in which Python's default handler is in force.
"""

from __future__ import annotations

import os
import signal
import sys
from typing import NoReturn

from optcoord import interrupts

__all__ = ["main"]


def main() -> int:
    """Run the command line (``optcoord ...``); returns the exit status."""
    interrupts.install()
    status: int | None = None
    try:
        from optcoord.cli import main as run

        status = run()
    except BaseException as exc:
        if status is not None and isinstance(exc, KeyboardInterrupt):
            return status  # a signal just after the command returned: its status stands
        number = interrupts.received()
        if number is None and isinstance(exc, KeyboardInterrupt):
            number = getattr(exc, "signal_number", signal.SIGINT)
        if number is None:
            raise  # argparse's SystemExit, or a genuine error (with its traceback)
        _stop_during_start_up(number)  # during start-up, before the run's own handlers
    finally:
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, signal.SIG_IGN)  # the status is decided: nothing interrupts it
    return status


def _stop_during_start_up(number: int) -> NoReturn:
    """One line and the shell's status, without the interpreter's finalisation: a library whose
    import was interrupted half-way (its native threads started, its module not) can crash
    while the interpreter shuts down, and nothing of the command exists yet to clean up."""
    for n in (signal.SIGINT, signal.SIGTERM):
        signal.signal(n, signal.SIG_IGN)
    name = signal.Signals(number).name
    print(f"optcoord: interrupted by {name}; no result was written", file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(interrupts.exit_status(number))


if __name__ == "__main__":
    raise SystemExit(main())
