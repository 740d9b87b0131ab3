"""SIGINT and SIGTERM stop a run with 130 or 143 and one line, inside IPOPT too, and leave no
output that looks complete."""

import fcntl
import os
import pty
import select
import signal
import struct
import subprocess
import sys
import termios
import textwrap
import time
from pathlib import Path

import pytest

from optcoord import interrupts
from optcoord.errors import Interrupted
from optcoord.io.examples import example_path

EXE = Path(sys.executable).with_name("optcoord")
COMMAND = [str(EXE)] if EXE.exists() else [sys.executable, "-m", "optcoord.cli"]


def start(args, tmp_path):
    """The command with its stderr on a pseudo-terminal, so that it draws its progress bar."""
    primary, secondary = pty.openpty()
    # a terminal of 40 x 120 characters (a fresh pty has no size, and tqdm draws no bar in 0)
    fcntl.ioctl(secondary, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
    proc = subprocess.Popen(
        [*COMMAND, *args],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=secondary,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    os.close(secondary)
    proc.terminal = primary
    return proc


def _read(fd, proc, *, first=False):
    """What the command wrote to its terminal: the first output (``first``), or everything
    until it has exited and the terminal is quiet (a grandchild may keep the terminal open,
    so end-of-file is not waited for)."""
    chunks = []
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        ready, _, _ = select.select([fd], [], [], 0.5)
        if ready:
            try:
                chunk = os.read(fd, 4096)
            except OSError:  # EIO: every writer closed the terminal
                break
            chunks.append(chunk)
            if first or not chunk:
                break
        elif proc.poll() is not None:
            break
    return b"".join(chunks).decode(errors="replace")


def interrupt_after_first_line(proc, number, delay):
    """Wait for the command's progress bar on its terminal, then signal it.  Returns the exit
    status and the lines of stderr, each as the terminal shows it (the last ``\\r`` part)."""
    first = _read(proc.terminal, proc, first=True)
    assert first, "the command ended before reporting progress"
    time.sleep(delay)
    proc.send_signal(number)
    proc.communicate(timeout=120)
    text = first + _read(proc.terminal, proc)
    os.close(proc.terminal)
    shown = "\n".join(line.split("\r")[-1] for line in text.replace("\r\n", "\n").split("\n"))
    return proc.returncode, shown


def assert_nothing_left(tmp_path, out_name):
    assert not (tmp_path / out_name).exists()
    debris = [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert debris == [], debris


def test_sigterm_on_study_all_leaves_no_study_folder(tmp_path):
    proc = start(["study", "all", "--out", "all"], tmp_path)
    status, err = interrupt_after_first_line(proc, signal.SIGTERM, 2.0)
    assert status == 143
    assert err.strip().splitlines()[-1] == (
        "optcoord: interrupted by SIGTERM; no result was written"
    )
    assert "Traceback" not in err
    assert_nothing_left(tmp_path, "all")


def test_sigint_during_the_optimality_solves_exits_130(tmp_path):
    path = example_path("report_mpi_ring.toml")
    proc = start(["optimality", str(path), "--out", "report"], tmp_path)
    status, err = interrupt_after_first_line(proc, signal.SIGINT, 0.3)
    assert status == 130
    assert err.strip().splitlines()[-1] == "optcoord: interrupted by SIGINT; no result was written"
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert_nothing_left(tmp_path, "report")


SCRIPT = textwrap.dedent(
    """
    import os, signal
    import casadi as ca
    from optcoord import interrupts
    from optcoord.errors import Interrupted
    from optcoord.model.agents import AgentModel
    from optcoord.optimal.oracles.collocation import CollocationBestResponse, CollocationSettings
    from optcoord.optimal.network_ocp import NetworkOCP

    model = AgentModel.from_strings(
        ["x1", "x2"], ["u"],
        ["-x1 + x2", "-0.5*x1 - 0.5*x2*(1 - (cos(2*x1) + 2)**2)"], [["0"], ["cos(2*x1) + 2"]],
    )
    ocp = NetworkOCP.build([model, model], [[1, 1], [1, 1]], pinning=[1.0, 1.0])


    class Signal(ca.Callback):
        # agent 1's feedback u = 0, which sends SIGINT at its 50th evaluation (inside IPOPT)

        def __init__(self):
            ca.Callback.__init__(self)
            self.calls = None  # armed (set to 0) when the solve starts
            self.construct("signal", {"enable_fd": True})

        def get_n_in(self):
            return 1

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(4, 1)

        def eval(self, arg):
            if self.calls is None:
                return [ca.DM(0)]
            self.calls += 1
            if self.calls == 50:
                os.kill(os.getpid(), signal.SIGINT)
            return [ca.DM(0)]


    feedback = Signal()
    solver = CollocationBestResponse(
        ocp, 0, [feedback, feedback], settings=CollocationSettings(horizon=25, intervals=200),
    )
    def no_guess(*_):  # start IPOPT cold, so that the 50th call lands inside IPOPT
        raise RuntimeError("no closed-loop guess")

    solver._guess = no_guess
    with interrupts.handling():
        feedback.calls = 0
        try:
            result = solver.solve([0.5, -0.3, 0.2, 0.1])
            print("RESULT", result.status)
        except Interrupted as exc:
            print("INTERRUPTED", exc.signal_number, solver._solver.stats()["return_status"])
    """
)


def test_an_interrupt_inside_ipopt_is_never_a_result(tmp_path):
    """IPOPT catches the signal and returns; the solve must raise, not report a result."""
    script = tmp_path / "solve.py"
    script.write_text(SCRIPT)
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300, check=False
    )
    words = done.stdout.split()
    assert words[:2] == ["INTERRUPTED", str(int(signal.SIGINT))], done.stdout + done.stderr
    assert words[2] in interrupts.SOLVER_INTERRUPT_STATUSES
    assert "KeyboardInterrupt" not in done.stderr  # CasADi's own report is filtered out


def test_solver_statuses_and_exit_codes():
    assert interrupts.exit_status(signal.SIGINT) == 130
    assert interrupts.exit_status(signal.SIGTERM) == 143
    interrupts.raise_if_interrupted("Solve_Succeeded")  # no signal: nothing happens
    with pytest.raises(Interrupted) as info:
        interrupts.raise_if_interrupted("User_Requested_Stop")
    assert info.value.signal_number == signal.SIGINT
    before = signal.getsignal(signal.SIGTERM)
    with interrupts.handling():
        assert signal.getsignal(signal.SIGTERM) is not before
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_deferred_block_holds_the_first_signal_until_it_ends():
    """Inside :func:`interrupts.deferred` the signal is recorded at once and raised at the
    block's end; the block itself runs to completion."""
    finished = []
    with interrupts.handling():
        with pytest.raises(Interrupted) as info:
            with interrupts.deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                assert interrupts.received() == signal.SIGTERM
                finished.append("after the signal")
        assert finished == ["after the signal"]
        assert info.value.signal_number == signal.SIGTERM
        # the signal was raised once: a later deferred block (cleanup) is not interrupted by it
        with interrupts.deferred():
            pass
        # a second signal, in cleanup, raises nowhere
        os.kill(os.getpid(), signal.SIGINT)
        with interrupts.deferred():
            pass


def test_a_signal_in_a_nested_deferred_block_is_raised_by_the_outer_one():
    with interrupts.handling():
        with pytest.raises(Interrupted):
            with interrupts.deferred():
                with interrupts.deferred():
                    os.kill(os.getpid(), signal.SIGINT)
                # the inner block's end does not raise: the outer block is still deferring
                outer_went_on = True
        assert outer_went_on


def test_a_signal_held_while_the_block_fails_is_raised_in_the_failures_place():
    with interrupts.handling():
        with pytest.raises(Interrupted) as info:
            with interrupts.deferred():
                os.kill(os.getpid(), signal.SIGINT)
                raise ValueError("the task's own failure")
        assert isinstance(info.value.__context__, ValueError)
        with interrupts.deferred():  # nothing is left held
            pass


class _SlowFinalizer:
    """An object whose ``__del__`` is running when the signal arrives: Python only reports an
    exception raised there (``sys.unraisablehook``) and goes on."""

    def __del__(self):
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline and not interrupts.received():
            pass


def test_an_interrupt_swallowed_by_a_finalizer_is_raised_again():
    """The raise is lost inside ``__del__``; the command must still stop, at the next point
    where an exception can propagate, and the swallowed one is not reported as unraisable."""
    reported = []
    previous_hook = sys.unraisablehook
    sys.unraisablehook = reported.append
    try:
        with interrupts.handling(), interrupts.time_budget(0.05):
            with pytest.raises(Interrupted) as info:
                _SlowFinalizer()  # dropped at once: __del__ runs, and the alarm fires in it
                assert interrupts.received() == signal.SIGALRM
                deadline = time.monotonic() + 2.0
                while time.monotonic() < deadline:
                    pass
                pytest.fail("the interrupt was lost")
    finally:
        sys.unraisablehook = previous_hook
    assert info.value.signal_number == signal.SIGALRM
    assert reported == []


def test_other_unraisable_exceptions_still_reach_the_previous_hook():
    class Failing:
        def __del__(self):
            raise ValueError("a finalizer's own failure")

    reported = []
    previous_hook = sys.unraisablehook
    sys.unraisablehook = reported.append
    try:
        with interrupts.handling():
            Failing()
    finally:
        sys.unraisablehook = previous_hook
    assert [type(r.exc_value) for r in reported] == [ValueError]


def test_a_swallowed_interrupt_delivered_again_inside_a_deferred_block_waits_for_its_end():
    finished = []
    with interrupts.handling(), interrupts.time_budget(0.05):
        with pytest.raises(Interrupted) as info:
            _SlowFinalizer()
            with interrupts.deferred():
                deadline = time.monotonic() + 0.5  # the delivery again comes 10 ms in
                while time.monotonic() < deadline:
                    pass
                finished.append("the block ran to its end")
    assert finished == ["the block ran to its end"]
    assert info.value.signal_number == signal.SIGALRM


def test_the_hook_recognises_its_own_frames():
    """The handler must not raise inside the unraisable hook (Python would swallow it there
    too): it tells the hook's frames, and those it calls, from the rest."""
    frames = []
    hook = interrupts._Redelivering(lambda unraisable: frames.append(sys._getframe()))
    hook(type("Unraisable", (), {"exc_value": ValueError()})())
    assert interrupts._inside_the_hook(frames[0])  # called from the hook
    assert not interrupts._inside_the_hook(sys._getframe())
    assert not interrupts._inside_the_hook(None)
