"""Lazy public names for the package ``__init__`` modules.

A subpackage lists its public names and the submodule that defines each; the submodule is
imported on first access (PEP 562), so that ``import optcoord`` and the light commands never
import cvxpy, casadi or matplotlib.

A public name may be the name of a submodule too (a function ``f`` of a module ``pkg/f.py``,
exported by ``pkg``).  Importing a submodule binds
it on its package under its name, which would hide the function; the package is therefore of a
module class that keeps its public names (:class:`_Exports`): the name is the function whatever
was imported before, and the submodule stays in ``sys.modules`` for ``from ... import``.
"""

from __future__ import annotations

import importlib
import sys
import types
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_exports"]


class _Exports(types.ModuleType):
    """A package whose public names win over its submodules of the same name."""

    def __setattr__(self, name: str, value: Any) -> None:
        public = self.__dict__.get("_public_names", ())
        if (
            name in public
            and isinstance(value, types.ModuleType)
            and value.__name__ == f"{self.__name__}.{name}"
        ):
            return  # the import system binding the submodule: the public name stays
        super().__setattr__(name, value)


def lazy_exports(
    package: str, modules: Mapping[str, tuple[str, ...]]
) -> tuple[Callable[[str], Any], Callable[[], list[str]], list[str]]:
    """``(__getattr__, __dir__, __all__)`` for a package whose submodule ``package.M`` defines
    the names ``modules[M]``.

    Examples
    --------
    >>> getattr_, dir_, all_ = lazy_exports("optcoord.model", {"network": ("Topology",)})
    >>> getattr_("Topology").__name__, dir_(), all_
    ('Topology', ['Topology'], ['Topology'])
    """
    table = {name: home for home, names in modules.items() for name in names}
    module = sys.modules.get(package)
    if module is not None and type(module) is types.ModuleType:
        module._public_names = frozenset(table)  # type: ignore[attr-defined]
        module.__class__ = _Exports

    def __getattr__(name: str) -> Any:
        if name not in table:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f"{package}.{table[name]}"), name)

    def __dir__() -> list[str]:
        return sorted(table)

    return __getattr__, __dir__, sorted(table)
