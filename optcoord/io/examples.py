"""The problem files shipped with the package (``optcoord/examples``)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["example_path"]


def example_path(name: str) -> Path:
    """Path of a problem file shipped in ``optcoord/examples``.

    Examples
    --------
    >>> example_path("report_sequence_7.toml").name
    'report_sequence_7.toml'
    """
    return Path(str(resources.files("optcoord") / "examples" / name))
