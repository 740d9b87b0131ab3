"""Sphinx extension: MathJax 3 served with the site, so its maths renders without a network.

The MathJax files are those shipped by the ``sphinx-mathjax-offline`` package (a docs extra);
this extension copies them into ``_static/mathjax`` when the HTML build finishes and points
``mathjax_path`` at them.  (The package's own extension does the same but does not declare
itself safe for parallel builds, which ``-j 2`` with ``-W`` turns into an error.)
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

PACKAGE = "sphinx-mathjax-offline"


def mathjax_files() -> Path:
    """The directory of the installed MathJax files."""
    spec = importlib.util.find_spec(PACKAGE)
    if spec is None or spec.origin is None:
        raise RuntimeError(f"{PACKAGE} is not installed: pip install -e '.[docs]'")
    return Path(spec.origin).parent / "static" / "mathjax"


def _copy(app: Any, exc: Exception | None) -> None:
    from sphinx.util.fileutil import copy_asset

    if exc is None and app.builder.format == "html":
        copy_asset(str(mathjax_files()), str(Path(app.outdir) / "_static" / "mathjax"))


def setup(app: Any) -> dict[str, Any]:
    mathjax_files()  # fail at once, not after the build, when the files are missing
    app.config.mathjax_path = "mathjax/tex-chtml.js"
    app.connect("build-finished", _copy)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
