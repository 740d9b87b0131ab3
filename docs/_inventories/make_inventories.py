"""Write the offline intersphinx inventories of docs/conf.py (``python make_inventories.py``).

An online build reads each project's own ``objects.inv``.  A build without network (CI, a
laptop on a train) reads these instead: small inventories, in Sphinx's format, of the names
optcoord's pages and docstrings refer to, each at the page where that project documents it.
Add a name here when a page starts to use one (the nitpicky build fails until you do).
"""

from __future__ import annotations

import zlib
from pathlib import Path

HERE = Path(__file__).resolve().parent

# project -> (version, [(name, role, page#anchor)]); "$" in the anchor is the name
OBJECTS: dict[str, tuple[str, list[tuple[str, str, str]]]] = {
    "python": (
        "3.11",
        [
            ("collections.abc.Callable", "py:class", "library/collections.abc.html#$"),
            ("collections.abc.Iterator", "py:class", "library/collections.abc.html#$"),
            ("collections.abc.Mapping", "py:class", "library/collections.abc.html#$"),
            ("collections.abc.Sequence", "py:class", "library/collections.abc.html#$"),
            ("pathlib.Path", "py:class", "library/pathlib.html#$"),
            ("argparse.ArgumentParser", "py:class", "library/argparse.html#$"),
            ("ast", "py:module", "library/ast.html#module-ast"),
            ("ast.parse", "py:function", "library/ast.html#$"),
            ("ast.expr", "py:class", "library/ast.html#$"),
            ("ast.AST", "py:class", "library/ast.html#$"),
            ("typing.IO", "py:class", "library/typing.html#$"),
            ("typing.BinaryIO", "py:class", "library/typing.html#$"),
            ("os.replace", "py:function", "library/os.html#$"),
        ],
    ),
    "numpy": (
        "2",
        [
            ("numpy.ndarray", "py:class", "reference/generated/numpy.ndarray.html#$"),
            ("numpy.dtype", "py:class", "reference/generated/numpy.dtype.html#$"),
            ("numpy.float64", "py:class", "reference/arrays.scalars.html#$"),
            ("numpy.int64", "py:class", "reference/arrays.scalars.html#$"),
            ("numpy.int8", "py:class", "reference/arrays.scalars.html#$"),
            ("numpy.bool", "py:class", "reference/arrays.scalars.html#$"),
            ("numpy.random.Generator", "py:class", "reference/random/generator.html#$"),
            ("numpy.searchsorted", "py:function", "reference/generated/numpy.searchsorted.html#$"),
            ("numpy.typing.NDArray", "py:data", "reference/typing.html#$"),
            ("numpy.typing.ArrayLike", "py:data", "reference/typing.html#$"),
        ],
    ),
    "scipy": (
        "1",
        [
            ("scipy.sparse.csr_array", "py:class", "reference/generated/$.html#$"),
            ("scipy.optimize.milp", "py:function", "reference/generated/$.html#$"),
            ("scipy.optimize.linprog", "py:function", "reference/generated/$.html#$"),
            ("scipy.sparse.linalg.expm_multiply", "py:function", "reference/generated/$.html#$"),
            (
                "scipy.sparse.csgraph.connected_components",
                "py:function",
                "reference/generated/$.html#$",
            ),
            ("scipy.integrate", "py:module", "reference/integrate.html#module-scipy.integrate"),
        ],
    ),
    "cvxpy": (
        "1",
        [
            ("cvxpy.problems.problem.Problem", "py:class", "api_reference/cvxpy.problems.html#$"),
            (
                "cvxpy.expressions.constants.parameter.Parameter",
                "py:class",
                "api_reference/cvxpy.expressions.html#$",
            ),
        ],
    ),
    "control": (
        "0.10",
        [
            ("control.care", "py:function", "generated/$.html#$"),
            ("control.dare", "py:function", "generated/$.html#$"),
            ("control.lyap", "py:function", "generated/$.html#$"),
        ],
    ),
}


def inventory(project: str, version: str, objects: list[tuple[str, str, str]]) -> bytes:
    """Sphinx's inventory format, version 2: a header, then zlib-compressed lines of
    ``name domain:role priority uri display`` (``$`` in the uri stands for the name)."""
    header = (
        "# Sphinx inventory version 2\n"
        f"# Project: {project}\n"
        f"# Version: {version}\n"
        "# The remainder of this file is compressed using zlib.\n"
    ).encode()
    body = "".join(
        f"{name} {role} 1 {uri.replace('$', name) if uri.count('$') > 1 else uri} -\n"
        for name, role, uri in objects
    )
    return header + zlib.compress(body.encode())


def main() -> None:
    for project, (version, objects) in OBJECTS.items():
        (HERE / f"{project}.inv").write_bytes(inventory(project, version, objects))


if __name__ == "__main__":
    main()
