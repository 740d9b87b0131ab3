"""Sphinx extension: the API reference pages, one per public module, from ``__all__``.

Each public module (no leading underscore) of ``optcoord`` and ``verify`` gets a page with its
docstring and an autodoc entry for every name of its ``__all__`` that it defines; a name it
only re-exports (the packages' lazy exports, a class moved to its own module) is listed with a
link to where it is defined, so that each object is described once.  A name whose home is no
public module's ``__all__`` (``optcoord.__version__``) is described where it is exported.  The
studies get one page of their docstrings (they are scripts, ``python -m studies.NAME``).  The
pages are written to ``docs/api/`` (not kept in git) when the build starts.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import types
from pathlib import Path
from typing import Any

PACKAGES = ("optcoord", "verify")


def public_modules(package: str) -> list[str]:
    """The package and its submodules whose dotted names have no part starting with ``_``."""
    root = importlib.import_module(package)
    names = [package]
    for info in pkgutil.walk_packages(root.__path__, package + "."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return sorted(names)


def bindings(module: Any) -> dict[str, str | None]:
    """Top-level names a module's source binds itself (def, class, assignment), each with the
    source of its assigned value (None for a def or class, or a name unpacked from a tuple)."""
    try:
        source = inspect.getsource(module)
    except (OSError, TypeError):
        return {}
    found: dict[str, str | None] = {}
    for node in ast.parse(source).body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            found[node.name] = None
        elif isinstance(node, ast.Assign | ast.AnnAssign) and node.value is not None:
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                if isinstance(target, ast.Name):
                    found[target.id] = ast.get_source_segment(source, node.value)
                else:
                    found.update((n.id, None) for n in ast.walk(target) if isinstance(n, ast.Name))
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            found[node.target.id] = None
    return found


def _is_alias(obj: Any) -> bool:
    """A type alias (``X = A | B``, ``Callable[...]``): typing would expand it in full."""
    return isinstance(obj, types.UnionType | types.GenericAlias) or type(obj).__module__ == "typing"


def _alias_entry(module: str, name: str, alias: str) -> str:
    """A ``py:data`` entry for a type alias: its doc-comment or docstring, and its source."""
    from sphinx.pycode import ModuleAnalyzer

    docs = ModuleAnalyzer.for_module(module).find_attr_docs().get(("", name), [])
    body = "".join(f"   {line}\n" for line in docs)
    return f".. py:data:: {name}\n   :module: {module}\n\n{body}\n   Alias of ``{alias}``.\n"


def _kind(obj: Any) -> str:
    if inspect.isclass(obj):
        return "autoexception" if issubclass(obj, BaseException) else "autoclass"
    if inspect.isfunction(obj) or inspect.isbuiltin(obj):
        return "autofunction"
    return "autodata"


def _title(text: str, mark: str = "=") -> str:
    return f"{text}\n{mark * len(text)}\n"


def module_page(name: str, home: dict[tuple[int, str], str]) -> str:
    """The reST of one module's page; ``home`` maps (id(object), name) to the module that
    defines that object under that name."""
    module = importlib.import_module(name)
    own = bindings(module)
    lines = [_title(f"``{name}``"), f".. automodule:: {name}\n   :no-members:\n"]
    elsewhere = []
    for item in getattr(module, "__all__", []):
        obj = getattr(module, item)
        where = home.get((id(obj), item))
        if where in (None, name):  # defined here, or where no public module lists it
            alias = own.get(item) if _is_alias(obj) else None
            if alias is not None:  # as the source writes it, not as typing expands it
                lines.append(_alias_entry(name, item, alias))
                continue
            kind = _kind(obj)
            options = "   :members:\n   :show-inheritance:\n" if kind == "autoclass" else ""
            lines.append(f".. {kind}:: {name}.{item}\n{options}")
        else:
            elsewhere.append(f"* :obj:`{item} <{where}.{item}>`")
    if elsewhere:
        lines.append(_title("Also here", "-"))
        lines.append("Defined in another module and importable from this one:\n")
        lines.extend(elsewhere)
        lines.append("")
    return "\n".join(lines)


def homes(modules: list[str]) -> dict[tuple[int, str], str]:
    """Where each public object is defined under each of its public names: the module that
    binds the name in its own source (for classes and functions, their ``__module__`` when
    that module is public).  ``METHODS = GAIN_METHODS`` documents the tuple under both names,
    each in its own module."""
    home: dict[tuple[int, str], str] = {}
    for name in modules:
        module = importlib.import_module(name)
        own = bindings(module)
        for item in getattr(module, "__all__", []):
            obj = getattr(module, item)
            declared = getattr(obj, "__module__", None)
            if (inspect.isclass(obj) or inspect.isfunction(obj)) and declared in modules:
                home[(id(obj), item)] = declared
            elif item in own:
                home.setdefault((id(obj), item), name)
    return home


def studies_page() -> str:
    import studies

    lines = [
        _title("Studies"),
        "Each simulation of the report, reproduced by a script: ``python -m studies.NAME "
        "--out DIR [--quick]`` or ``optcoord study NAME``.\n",
        ".. automodule:: studies\n   :members:\n",
    ]
    for info in sorted(pkgutil.iter_modules(studies.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        lines.append(f".. automodule:: studies.{info.name}\n   :no-members:\n")
    return "\n".join(lines)


def write_pages(out: Path) -> list[str]:
    """Write every page under ``out``; returns the module names, in order."""
    out.mkdir(parents=True, exist_ok=True)
    modules = [m for package in PACKAGES for m in public_modules(package)]
    home = homes(modules)
    for name in modules:
        _write(out / f"{name}.rst", module_page(name, home))
    _write(out / "studies.rst", studies_page())
    toc = "\n".join(f"   {name}" for name in modules)
    listing = "\n".join(f"* :mod:`{name}`: {first_paragraph(name)}" for name in modules)
    index = (
        _title("API reference")
        + "\nEvery public module of ``optcoord`` and of the independent checkers ``verify``, "
        "with every name of its ``__all__``.  Start from :mod:`optcoord` (the names a script "
        "needs) or :mod:`verify` (the checkers).\n\n"
        f".. toctree::\n   :hidden:\n   :maxdepth: 1\n\n{toc}\n   studies\n\n"
        f"{listing}\n* :doc:`studies`: the scripts that reproduce the report's simulations.\n"
    )
    _write(out / "index.rst", index)
    kept = {f"{name}.rst" for name in modules} | {"studies.rst", "index.rst"}
    for stale in out.glob("*.rst"):  # the page of a module moved or removed since
        if stale.name not in kept:
            stale.unlink()
    return modules


def first_paragraph(name: str) -> str:
    """The first paragraph of a module's docstring on one line (its summary), or a note that
    it has none."""
    doc = inspect.getdoc(importlib.import_module(name)) or ""
    paragraph = " ".join(doc.strip().split("\n\n", 1)[0].split())
    # cross-references written relative to the module would not resolve on the index page:
    # the names are shown as literals (the module's page links them)
    return _ROLE.sub(_literal, paragraph) or "(no docstring)"


_ROLE = re.compile(r":[a-z]+(?::[a-z]+)?:`(~?)([^`<]+?)(?:\s*<[^>]*>)?`")


def _literal(found: re.Match[str]) -> str:
    text = found.group(2).strip()
    return f"``{text.rsplit('.', 1)[-1] if found.group(1) else text}``"


def _write(path: Path, text: str) -> None:
    """Write only when changed, so that Sphinx re-reads only the pages that changed."""
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def _generate(app: Any, config: Any) -> None:
    write_pages(Path(app.srcdir) / "api")


def setup(app: Any) -> dict[str, Any]:
    app.connect("config-inited", _generate)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
