"""Exception hierarchy of optcoord.

Exceptions are for input that cannot be run: a malformed problem file, an array of the wrong
shape, a matrix that is not a sensing/communication matrix.  Outcomes of a computation that ran
(an infeasible gain problem, a policy that is not admissible, a condition that does not hold) are
statuses on result objects, never exceptions (docs/architecture.md).

Every class refines the built-in it specialises, so ``except ValueError`` keeps working for
callers who do not know optcoord's types.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = [
    "DimensionError",
    "ExpressionError",
    "Interrupted",
    "LimitError",
    "OptcoordError",
    "OutputError",
    "SpecError",
    "TopologyError",
    "did_you_mean",
]


def did_you_mean(word: object, choices: Sequence[str]) -> str:
    """``"did you mean 'X'? "`` for the choice closest to a misspelt ``word`` (difflib's
    ratio at least 0.6), else the empty string: the start of a message that then lists every
    choice."""
    import difflib

    if not isinstance(word, str):
        return ""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"did you mean {close[0]!r}? " if close else ""


class OptcoordError(Exception):
    """Base class of every exception raised deliberately by optcoord."""


class DimensionError(OptcoordError, ValueError):
    """An array has the wrong shape, or two arrays that must agree in size do not."""


class TopologyError(OptcoordError, ValueError):
    """A matrix is not a valid sensing/communication matrix S (report (6)).

    S must be square, contain only zeros and ones, and have ``S[i, i] == 1``; every matrix of a
    sequence must have the same size.
    """


class ExpressionError(OptcoordError, ValueError):
    """An expression string uses something outside the whitelisted grammar.

    Attributes
    ----------
    token : str
        The offending token or construct, as the user wrote it.
    """

    def __init__(self, message: str, *, token: str = "") -> None:
        super().__init__(message)
        self.token = token


class SpecError(OptcoordError, ValueError):
    """A problem file cannot be used.

    The message is one line naming the file, the key (a dotted path such as
    ``network.matrices[1][0][2]``) and what was expected.

    Attributes
    ----------
    path : str
        The file, or ``"<dict>"`` when the spec came from a Python mapping.
    key : str
        Dotted path of the offending key.
    """

    def __init__(self, path: str, key: str, expected: str) -> None:
        self.path = path
        self.key = key
        self.expected = expected
        where = f"{path}: {key}: " if key else f"{path}: "
        super().__init__(where + expected)


class LimitError(OptcoordError, ValueError):
    """An input is larger than a resource limit in force (:mod:`optcoord.limits`).

    The message names the limit, the value and the ``--limit`` flag that raises it.
    """


class OutputError(OptcoordError):
    """An output directory (``--out``) cannot be used: it is a file, it holds files optcoord did
    not write, another run is writing it, or it cannot be created.  The message names the
    user's path."""


class Interrupted(KeyboardInterrupt):
    """The run was stopped by a signal (SIGINT or SIGTERM, or SIGALRM when it passed its time
    budget); see :mod:`optcoord.interrupts`.

    A :class:`KeyboardInterrupt` (not an :class:`Exception`), so that no ``except Exception``
    on the way up can swallow it.

    Attributes
    ----------
    signal_number : int
        The signal received; the command line exits with ``128 + signal_number``.
    """

    def __init__(self, signal_number: int) -> None:
        super().__init__(f"interrupted by signal {signal_number}")
        self.signal_number = signal_number
