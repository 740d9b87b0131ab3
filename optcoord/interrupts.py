"""Clean interrupts: SIGINT and SIGTERM stop a run with exit 130 or 143, and never a result.

:func:`handling` installs handlers that record the signal and raise
:class:`~optcoord.errors.Interrupted` (a :class:`KeyboardInterrupt`), so ``finally`` blocks run
and staged output is removed (:mod:`optcoord.io.staged_output` commits nothing once a signal was
received).  :func:`time_budget` delivers SIGALRM to the same handler when a command passes its
time budget (the ``seconds`` limit), so a run over budget stops exactly as an interrupted one.
:func:`deferred` holds the raise until a short call into a library that cannot be interrupted
cleanly has returned.

**The late-interrupt contract.**  A result is committed inside :func:`committing`: the signals
are ignored from the instant the commit (a rename) starts, so the command finishes (prints its
summary) and exits with its own status.  An interrupt
therefore gives either exit 0 (or 1) with the complete output, or 130/143 with no output -
never an output and 130, never a partial one.

Native solvers catch the exception themselves: CasADi turns it into IPOPT's
``User_Requested_Stop`` or ``NonIpopt_Exception_Thrown`` and returns.  Every solver call site
therefore asks :func:`raise_if_interrupted` after the solve, so that an interrupted solve is
never reported as a result.
"""

from __future__ import annotations

import _thread
import io
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any, TextIO

from optcoord.errors import Interrupted

__all__ = [
    "SOLVER_INTERRUPT_STATUSES",
    "acknowledge",
    "committed",
    "committing",
    "deferred",
    "exit_status",
    "handling",
    "install",
    "raise_if_interrupted",
    "received",
    "time_budget",
]

SOLVER_INTERRUPT_STATUSES = frozenset({"User_Requested_Stop", "NonIpopt_Exception_Thrown"})
"""IPOPT/CasADi return statuses that a signal can produce: with a signal recorded, the solve was
interrupted (``User_Requested_Stop`` is one in any case)."""

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_received: list[int] = []
_committed: list[bool] = []
_committing: list[bool] = []
_deferring: list[bool] = []
_held: list[int] = []
_swallowed: list[int] = []
_REDELIVERY_DELAY = 0.01  # seconds


def committed() -> bool:
    """Whether this command's result was committed (signals are ignored from then on)."""
    return bool(_committed)


@contextmanager
def committing() -> Iterator[None]:
    """Commit a result: raise if a signal was received, else run the block (the rename that
    publishes the result), ignoring the signals during it and after it.

    The handler itself ignores them (a thread's signal mask would not do: a signal sent to the
    process is delivered through any thread that does not block it, and native libraries start
    threads of their own)."""
    raise_if_interrupted()
    _committing.append(True)
    try:
        yield
        _committed.append(True)
    finally:
        _committing.clear()


@contextmanager
def deferred() -> Iterator[None]:
    """Hold a first signal received during the block and raise it when the block ends.

    For a short call into a library that an exception cannot interrupt cleanly: Dask's
    ``distributed.utils.sync`` (behind ``Future.result`` and ``Client.scatter``), interrupted
    before its coroutine has started on the event-loop thread, schedules a cancel callback that
    fails with a ``NameError`` and logs that traceback from the loop's thread.  The signal is
    recorded at once (:func:`received`); only the raise waits, and it takes the place of an
    exception the block raised (the stop is what was asked for)."""
    _deferring.append(True)
    try:
        yield
    finally:
        _deferring.pop()
        if _held and not _deferring:
            raise Interrupted(_held.pop())


def received() -> int | None:
    """The first signal received inside :func:`handling`, or None."""
    return _received[0] if _received else None


def exit_status(signal_number: int) -> int:
    """The shell's convention: 128 + the signal number (130 for SIGINT, 143 for SIGTERM)."""
    return 128 + signal_number


def raise_if_interrupted(solver_status: str | None = None) -> None:
    """Raise :class:`~optcoord.errors.Interrupted` if a signal was received, or if
    ``solver_status`` says the solver was stopped by the user (``User_Requested_Stop``)."""
    number = received()
    if number is None and solver_status == "User_Requested_Stop":
        number = signal.SIGINT
    if number is not None:
        raise Interrupted(number)


def acknowledge() -> int | None:
    """Take the signal received (and forget it): for a command that keeps what finished
    before the signal (``optcoord campaign``) and reports the stop itself."""
    number = received()
    _received.clear()
    return number


def _handler(number: int, frame: FrameType | None) -> None:
    if _committed or _committing:  # the result is (being) published: the command finishes
        return
    if _swallowed:  # the first raise was lost in a finalizer: this delivery raises it again
        if _inside_the_hook(frame):  # raised there, it would be swallowed again
            _deliver_again(number)
        elif _deferring:
            _held.append(_swallowed.pop())
        else:
            raise Interrupted(_swallowed.pop())
        return
    first = not _received
    _received.append(number)
    if first and _deferring:  # raised when the deferred block ends
        _held.append(number)
    elif first:  # a second signal during cleanup must not interrupt the cleanup itself
        raise Interrupted(number)


class _WithoutSolverInterruptWarnings(io.TextIOBase):
    """A stderr that drops CasADi's own report of an interrupt (``WARNING("KeyboardInterrupt
    Exception")``): the command prints its one line instead.  Lines pass through whole."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.pending = ""

    def write(self, text: str) -> int:
        self.pending += text
        *lines, self.pending = self.pending.split("\n")
        for line in lines:
            if not (line.startswith("CasADi -") and "KeyboardInterrupt" in line):
                self.stream.write(line + "\n")
        return len(text)

    def flush(self) -> None:
        if self.pending:
            self.stream.write(self.pending)
            self.pending = ""
        self.stream.flush()

    def isatty(self) -> bool:  # progress bars ask (optcoord.progress)
        return bool(getattr(self.stream, "isatty", lambda: False)())

    def fileno(self) -> int:  # and measure the terminal's width through it
        return self.stream.fileno()


class _Redelivering:
    """An unraisable hook that delivers a swallowed :class:`~optcoord.errors.Interrupted` again
    (its signal, to :func:`_handler`) and passes everything else to ``previous``."""

    def __init__(self, previous: Callable[[Any], object]) -> None:
        self.previous = previous

    def __call__(self, unraisable: Any) -> None:
        error = unraisable.exc_value
        if isinstance(error, Interrupted) and signal.getsignal(error.signal_number) is _handler:
            _swallowed[:] = [error.signal_number]
            _deliver_again(error.signal_number)
        else:
            self.previous(unraisable)


def _deliver_again(number: int) -> None:
    """Send the signal to the handler again, from another thread, a moment later.

    From the main thread, the handler would run at once, inside the hook (the check for pending
    signals follows every call), and so would a thread's delivery that the main thread waits
    for (it waits for a thread to start).  Delivered 10 ms later, it is handled where the main
    thread then is, which is past the hook unless the hook is still running; then the handler
    asks again."""

    def deliver() -> None:
        if signal.getsignal(number) is _handler:  # not once the block's handlers are gone
            _thread.interrupt_main(signal.Signals(number))

    timer = threading.Timer(_REDELIVERY_DELAY, deliver)
    timer.daemon = True
    timer.start()


def _inside_the_hook(frame: FrameType | None) -> bool:
    """Whether ``frame`` is the unraisable hook's, or called from it."""
    while frame is not None:
        if frame.f_code is _Redelivering.__call__.__code__:
            return True
        frame = frame.f_back
    return False


def install() -> None:
    """Install the handlers of :func:`handling` for the rest of the process (the executable's
    start-up, :mod:`optcoord.launcher`); main thread only."""
    for s in _SIGNALS:
        signal.signal(s, _handler)
    sys.unraisablehook = _Redelivering(sys.unraisablehook)


@contextmanager
def handling() -> Iterator[None]:
    """Record SIGINT and SIGTERM and raise :class:`~optcoord.errors.Interrupted` on the first one;
    the previous handlers (and ``sys.stderr``) are restored on exit.  Only the main thread can
    install handlers; elsewhere this is a no-op."""
    _received.clear()
    _committed.clear()
    _held.clear()
    _swallowed.clear()
    try:
        previous = {s: signal.signal(s, _handler) for s in _SIGNALS}
    except ValueError:  # not the main thread
        yield
        return
    stderr, unraisable_hook = sys.stderr, sys.unraisablehook
    sys.stderr = _WithoutSolverInterruptWarnings(stderr)
    sys.unraisablehook = _Redelivering(unraisable_hook)
    try:
        yield
    finally:
        sys.stderr.flush()
        sys.stderr, sys.unraisablehook = stderr, unraisable_hook
        _swallowed.clear()
        for s, h in previous.items():
            signal.signal(s, h)
        _received.clear()  # the block's signals were its own (a script may run several)


@contextmanager
def time_budget(seconds: float) -> Iterator[None]:
    """Deliver SIGALRM to the handler of :func:`handling` after ``seconds`` of wall-clock time:
    the block stops as an interrupted one (:class:`~optcoord.errors.Interrupted` with
    ``signal_number`` SIGALRM).  Only the main thread can set the alarm; elsewhere this is a
    no-op."""
    try:
        previous = signal.signal(signal.SIGALRM, _handler)
    except ValueError:  # not the main thread
        yield
        return
    signal.setitimer(signal.ITIMER_REAL, min(seconds, 1e9))  # 1e9 s: the timer's own range
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
