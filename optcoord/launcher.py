"""The ``optcoord`` executable: :func:`optcoord.cli.main` with the signals handled from the
first instant.

Starting the command imports numpy, scipy and the solvers, a second or two in which Python's own
SIGINT handler would print a ``KeyboardInterrupt`` traceback.  :func:`main` installs
:mod:`optcoord.interrupts`'s handlers before importing anything heavy, so an interrupt during
start-up is the same one line and exit 130 (or 143) as during the run, and once the command has
returned its status is kept: the signals are ignored while the process exits.
"""

from __future__ import annotations

import signal
import sys

from optcoord import interrupts

__all__ = ["main"]


def main() -> int:
    """Run the command line (``optcoord ...``); returns the exit status."""
    interrupts.install()
    status = None
    try:
        from optcoord.cli import main as run

        status = run()
    except KeyboardInterrupt as exc:  # during start-up, before the run's own handlers
        if status is None:
            number = getattr(exc, "signal_number", signal.SIGINT)
            name = signal.Signals(number).name
            print(f"optcoord: interrupted by {name}; no result was written", file=sys.stderr)
            status = interrupts.exit_status(number)
    finally:
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, signal.SIG_IGN)  # the status is decided: nothing interrupts it
    return status


if __name__ == "__main__":
    raise SystemExit(main())
