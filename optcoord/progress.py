"""Progress bars for long work, on standard error (tqdm).

Long commands - ``demo``, ``study``, ``pi``, ``optimality``, ``campaign``, ``synth gains`` -
show a bar while they work: what is being done, how far, the rate and the time left.  Bars are
drawn only when standard error is a terminal and ``--quiet`` was not given (:func:`set_quiet`),
so logs, pipes and CI see none of them; results always go to standard output.  Where a bar
would be missing for minutes (the demo, every study), :func:`line` prints one plain line per
finished part instead when standard error is not a terminal.

Library code asks :func:`bar` for a bar and updates it; when bars are off it gets a silent one,
so callers never test whether to report.
"""

from __future__ import annotations

import sys
from typing import Any

__all__ = ["bar", "enabled", "line", "set_quiet"]

_QUIET = [False]


def set_quiet(quiet: bool) -> None:
    """Turn bars off (``--quiet``) or back on for this process."""
    _QUIET[0] = bool(quiet)


def enabled() -> bool:
    """Bars are drawn: not quiet, and standard error is a terminal."""
    return not _QUIET[0] and _on_terminal()


def _on_terminal() -> bool:
    isatty = getattr(sys.stderr, "isatty", None)
    return bool(isatty and isatty())


def bar(total: float | None, description: str, *, unit: str = "it", **options: Any) -> Any:
    """A tqdm bar on standard error, silent when :func:`enabled` is false.

    ``total`` may be a float (simulated seconds, for example); ``options`` go to tqdm.  Use as
    a context manager (it closes the bar) and call ``update(n)`` / ``set_postfix_str(text)``.
    """
    from tqdm import tqdm  # on first use: `--version` and `--help` never import it

    return tqdm(
        total=total,
        desc=description,
        unit=unit,
        file=sys.stderr,
        disable=not enabled(),
        dynamic_ncols=True,
        leave=False,
        **options,
    )


def line(text: str) -> None:
    """One plain progress line on standard error when bars are not drawn (not a terminal) and
    ``--quiet`` was not given; nothing on a terminal, where the bar says it."""
    if not _QUIET[0] and not _on_terminal():
        print(text, file=sys.stderr, flush=True)
