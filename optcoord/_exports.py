"""Lazy public names for the package ``__init__`` modules.

A subpackage lists its public names and the submodule that defines each; the submodule is
imported on first access (PEP 562), so that ``import optcoord`` and the light commands never
import cvxpy, casadi or matplotlib.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, table: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for a package whose name ``X`` lives in ``package.table[X]``.

    Examples
    --------
    >>> getattr_, dir_ = lazy_exports("optcoord.model", {"Topology": "network"})
    >>> getattr_("Topology").__name__, dir_()
    ('Topology', ['Topology'])
    """

    def __getattr__(name: str) -> Any:
        if name not in table:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f"{package}.{table[name]}"), name)

    def __dir__() -> list[str]:
        return sorted(table)

    return __getattr__, __dir__
