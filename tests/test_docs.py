"""The documentation site: it builds with warnings as errors (nitpicky: every cross-reference
resolves), every public name is in the API reference, and the external links go where the
projects document those objects.

The build here skips running the gallery (``-D plot_gallery=0``) and reads on two processes
(about 16 s); ``.ci/run`` builds the whole site, gallery included, with the same ``-W``.
"""

import importlib
import inspect
import os
import posixpath
import subprocess
import sys
from pathlib import Path

import pytest

# The site needs the docs extras (`pip install -e '.[docs]'`, which '.[dev]' includes): without
# them these tests are skipped, with this reason in the report (-rs).
for _extra in (
    "sphinx",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery",
    "pydata_sphinx_theme",
    "sphinx-mathjax-offline",
):
    pytest.importorskip(_extra, reason=f"the docs tests need {_extra}: pip install -e '.[docs]'")

from sphinx.util.inventory import InventoryFile  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "_ext"))
from api_pages import PACKAGES, public_modules  # noqa: E402


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "OPTCOORD_DOCS_QUICK": "1", "MPLBACKEND": "Agg"}
    run = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", "-j", "2",
         "-D", "plot_gallery=0", "-d", str(out / "doctrees"), "docs", str(out / "html")],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-4000:]
    with open(out / "html" / "objects.inv", "rb") as f:
        inventory = InventoryFile.load(f, "", posixpath.join)
    return out / "html", inventory


def _documented(inventory):
    """Every documented Python object, as the object itself (imported from its name)."""
    found = {}
    for role, items in inventory.items():
        if not role.startswith("py:") or role == "py:module":
            continue
        for name in items:
            module, _, attr = name.rpartition(".")
            try:
                found[name] = getattr(importlib.import_module(module), attr)
            except (ImportError, AttributeError, ValueError):
                continue  # a method or attribute of a class: not a module's name
    return found


def test_every_public_name_of_every_module_is_in_the_reference(site):
    _, inventory = site
    documented = _documented(inventory)
    by_id = {}
    for name, obj in documented.items():
        by_id.setdefault((id(obj), name.rpartition(".")[2]), []).append(name)
    missing = []
    for package in PACKAGES:
        for module_name in public_modules(package):
            module = importlib.import_module(module_name)
            assert f"{module_name}" in inventory["py:module"], module_name
            for item in getattr(module, "__all__", []):
                if (id(getattr(module, item)), item) not in by_id:
                    missing.append(f"{module_name}.{item}")
    assert not missing, f"not in the API reference: {missing}"


def test_every_status_constant_is_public_and_in_the_reference(site):
    _, inventory = site
    documented = set(_documented(inventory))
    statuses = []
    for package in PACKAGES:
        for module_name in public_modules(package):
            module = importlib.import_module(module_name)
            for name, value in vars(module).items():
                if name.endswith("STATUSES") and isinstance(value, tuple | frozenset):
                    statuses.append((module_name, name))
    assert len(statuses) >= 10  # the simulator's, the gains', PI's, Q-learning's, ...
    absent = [f"{m}.{n}" for m, n in statuses if not any(d.endswith("." + n) for d in documented)]
    assert not absent, absent


def test_the_reference_documents_each_object_once(site):
    _, inventory = site
    documented = _documented(inventory)
    seen = {}
    for name, obj in documented.items():
        if inspect.isclass(obj) or inspect.isfunction(obj):
            seen.setdefault(id(obj), []).append(name)
    twice = [names for names in seen.values() if len(names) > 1]
    assert not twice, twice


def test_external_links_point_at_each_projects_pages(site):
    html, _ = site
    pages = {p.name: p.read_text() for p in (html / "api").glob("*.html")}
    text = "".join(pages.values())
    for url in (
        "https://numpy.org/doc/stable/reference/generated/numpy.ndarray.html#numpy.ndarray",
        "https://docs.scipy.org/doc/scipy/reference/generated/scipy.optimize.milp.html",
        "https://python-control.readthedocs.io/en/latest/generated/control.care.html",
        "https://www.cvxpy.org/api_reference/cvxpy.problems.html",
        "https://docs.python.org/3/library/pathlib.html#pathlib.Path",
    ):
        assert url in text, url


def test_the_gallery_has_a_page_per_task_and_the_guide_every_markdown_page(site):
    html, _ = site
    examples = sorted(p.stem for p in (ROOT / "docs" / "gallery").glob("plot_*.py"))
    assert len(examples) == 8
    for name in examples:
        assert (html / "auto_examples" / f"{name}.html").is_file(), name
    for page in (ROOT / "docs").glob("*.md"):
        assert (html / f"{page.stem}.html").is_file(), page.name
    assert "Keep a Changelog" in (html / "changelog.html").read_text()


def test_numpydoc_reads_every_public_docstring_without_taking_prose_for_a_parameter():
    # prose after a Parameters section, indented like an entry, is read as a parameter named
    # by its first line (it was: "Returns a GainResult with ..." in GainSynthesizer.synthesize)
    import warnings

    from numpydoc.docscrape import NumpyDocString

    problems = []
    for package in PACKAGES:
        for module_name in public_modules(package):
            module = importlib.import_module(module_name)
            objects = [(module_name, module)]
            for item in getattr(module, "__all__", []):
                obj = getattr(module, item)
                objects.append((f"{module_name}.{item}", obj))
                if inspect.isclass(obj):
                    objects += [
                        (f"{module_name}.{item}.{k}", v)
                        for k, v in vars(obj).items()
                        if not k.startswith("_")
                        and (inspect.isfunction(v) or isinstance(v, property))
                    ]
            for name, obj in objects:
                doc = inspect.getdoc(obj)
                if not doc:
                    continue
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    parsed = NumpyDocString(doc)
                problems += [f"{name}: {w.message}" for w in caught]
                for section in ("Parameters", "Returns", "Attributes", "Raises", "Yields"):
                    for entry in parsed[section]:
                        words = entry.name.strip()
                        if " " in words and "," not in words and not words.startswith("*"):
                            problems.append(f"{name}: {section} entry {words[:60]!r}")
    assert not problems, problems


def test_every_name_a_gallery_script_imports_exists():
    # the build here does not run the gallery, so a name moved out of a module the gallery
    # imports from would only fail in the full build; the import statements are checked here
    import ast

    missing = []
    for script in sorted((ROOT / "docs" / "gallery").glob("plot_*.py")):
        for node in ast.walk(ast.parse(script.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                module = importlib.import_module(node.module)
                missing += [
                    f"{script.name}: {node.module}.{alias.name}"
                    for alias in node.names
                    if not hasattr(module, alias.name)
                ]
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    importlib.import_module(alias.name)
    assert not missing, missing


@pytest.mark.parametrize(
    "page", ["sign-consensus.html", "policy-iteration.html", "index.html", "getting-started.html"]
)
def test_the_site_renders_its_maths_offline_and_fits_the_window(site, page):
    """In chromium, served from the build alone (no network): MathJax from the site's own
    _static typesets every formula, nothing on the console, no sideways scrolling at 1280 px,
    and every link of the page resolves."""
    from browser import WIDTH, browse, console_lines

    html, _ = site
    text = (html / page).read_text()
    formulas = text.count("math notranslate")  # the formulas Sphinx wrote for MathJax
    assert "cdn.jsdelivr" not in text and "mathjax@" not in text
    if formulas:  # Sphinx loads MathJax on the pages with maths only
        assert 'src="_static/mathjax/tex-chtml.js"' in text
    result, log = browse(html, page)
    assert result["maths"] == formulas and (page.startswith(("index", "getting")) or formulas >= 3)
    # the theme's own note of the colour mode it applied (console.log, not a warning)
    assert console_lines(log, allowed=('"[PST]: Changed to light mode',)) == []
    scroll, client = result["width"]
    assert WIDTH - 30 < client <= WIDTH and scroll <= client
    assert [link for link in result["links"] if link[1] != 200] == []
