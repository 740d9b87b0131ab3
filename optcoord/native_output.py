"""Output that native solvers write straight to the process's file descriptors.

HiGHS (behind :mod:`optcoord.consensus.highs_programs` and scipy's solvers) prints some of
its internal diagnostics with C++ streams, past Python's ``sys.stdout``; in a campaign they reach
the terminal by the hundred.  :func:`silenced` points descriptors 1 and 2 at the null device
for the duration of one native call and restores them after.  Set the environment variable
``OPTCOORD_SOLVER_OUTPUT=1`` to let solver output through (for debugging a solver).

The descriptors belong to the process, so a call on one thread silences the others' native
output for its duration; optcoord's solvers run on one thread (campaign workers are
single-threaded processes).
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

__all__ = ["ENVIRONMENT_VARIABLE", "silenced"]

ENVIRONMENT_VARIABLE = "OPTCOORD_SOLVER_OUTPUT"
"""Set to ``1`` to let native solver output reach the terminal."""


@contextlib.contextmanager
def silenced() -> Iterator[None]:
    """Descriptors 1 and 2 point at the null device inside the block (unless
    ``OPTCOORD_SOLVER_OUTPUT=1``); Python's own streams are flushed first, so nothing written
    before the block is lost."""
    if os.environ.get(ENVIRONMENT_VARIABLE) == "1":
        yield
        return
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    saved: list[tuple[int, int]] = []
    try:
        null = os.open(os.devnull, os.O_WRONLY)
    except OSError:  # no null device: leave the output alone
        yield
        return
    try:
        for fd in (1, 2):
            with contextlib.suppress(OSError):
                saved.append((fd, os.dup(fd)))
                os.dup2(null, fd)
        yield
    finally:
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        os.close(null)
