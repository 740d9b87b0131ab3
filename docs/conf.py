"""Sphinx configuration of the optcoord documentation site.

Build (warnings are errors; ``.ci/run`` does the same)::

    sphinx-build -W -b html docs docs/_build

The Markdown pages are read by MyST, the API reference is generated from the docstrings
(``docs/_ext/api_pages.py``, numpydoc), and the gallery (``docs/gallery/plot_*.py``) is run by
sphinx-gallery at reduced size (``OPTCOORD_DOCS_QUICK=1``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
sys.path.insert(0, str(HERE.parent))  # verify/ and studies/ beside optcoord/

from optcoord import __version__  # noqa: E402

os.environ.setdefault("OPTCOORD_DOCS_QUICK", "1")  # the gallery runs at reduced size
os.environ.setdefault("MPLBACKEND", "Agg")

project = "optcoord"
author = "the optcoord developers"
copyright = "2026, the optcoord developers"
version = release = __version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.intersphinx",
    "sphinx.ext.mathjax",
    "offline_mathjax",  # MathJax from the installed package: the site works offline
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "api_pages",
    "type_names",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "screenshots", "gallery/GALLERY_HEADER.rst", "**.ipynb_checkpoints"]
templates_path: list[str] = []

# MyST: the Markdown pages link to each other's headings (`[...](file.md#heading)`).
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

# autodoc and numpydoc: signatures keep the source's annotations unevaluated and short.
autodoc_typehints = "signature"
autodoc_typehints_format = "short"
autodoc_member_order = "bysource"
autodoc_preserve_defaults = True
numpydoc_show_class_members = False  # the API pages list members themselves
numpydoc_validation_checks: set[str] = set()

# intersphinx: each project's own inventory when the network allows; otherwise the small
# inventories shipped in docs/_inventories (made by make_inventories.py for the names these
# pages use), so that an offline build (CI) still links to the same pages.
_INV = HERE / "_inventories"
intersphinx_mapping = {
    "python": ("https://docs.python.org/3/", (None, str(_INV / "python.inv"))),
    "numpy": ("https://numpy.org/doc/stable/", (None, str(_INV / "numpy.inv"))),
    "scipy": ("https://docs.scipy.org/doc/scipy/", (None, str(_INV / "scipy.inv"))),
    "cvxpy": ("https://www.cvxpy.org/", (None, str(_INV / "cvxpy.inv"))),
    "control": (
        "https://python-control.readthedocs.io/en/latest/",
        (None, str(_INV / "control.inv")),
    ),
}
intersphinx_timeout = 5

# Every cross-reference must resolve (the build is nitpicky and warnings are errors), except
# to objects no inventory documents: private names (a leading underscore in any part) and the
# libraries without an intersphinx inventory here (casadi, sympy, matplotlib, pyarrow).
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(.*\.)?_[A-Za-z_].*"),
    (r"py:.*", r"(casadi|ca|sympy|matplotlib|pyarrow)(\..*)?"),
    # annotations autodoc cannot evaluate (imported for type checking only, to break an
    # import cycle) are shown as written
    (r"py:class", r"FloatArray|NDArray|np\.(int8|intp)|np\.random\.Generator"),
]

sphinx_gallery_conf = {
    "examples_dirs": "gallery",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "show_memory": False,
    "matplotlib_animations": False,
    "reset_modules": ("matplotlib",),
    # the execution-times page loads its tables' scripts from CDNs: the site stays offline
    "write_computation_times": False,
}

html_theme = "pydata_sphinx_theme"
html_title = f"optcoord {release}"
html_static_path = ["_static"]
html_css_files = ["optcoord.css"]
html_context = {"default_mode": "light"}  # the theme's mode before a reader picks one
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "header_links_before_dropdown": 6,
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
