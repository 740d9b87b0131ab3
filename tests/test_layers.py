"""The layers import downwards only (docs/architecture.md), and verify/ imports
nothing of optcoord, transitively."""

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]

# Layer ranks, from the bottom.  A module may import modules of a strictly lower rank, and
# modules of its own subpackage; two subpackages of the same rank may not import each other.
RANKS = {
    "optcoord.errors": 0,
    "optcoord.limits": 0.5,  # resource limits and signals: above the errors they raise
    "optcoord.interrupts": 0.5,
    "optcoord.native_output": 0.5,
    "optcoord.progress": 0.5,  # progress bars on stderr (tqdm), for any layer's long work
    "optcoord._exports": 0,
    "optcoord._version": 0,
    "optcoord.model": 1,
    "optcoord.consensus": 2,
    "optcoord.optimal": 2,
    "optcoord.apps": 3,
    "verify": 4,  # the checkers: used by io (to write verdicts) and above
    "optcoord.io": 5,
    "optcoord.jobs": 6,
    "optcoord.campaign": 6.5,  # the campaign engine: runs the jobs as tasks
    "studies": 7,  # the studies, the demo and `optcoord study`
    "optcoord.cli": 8,
    "optcoord.cli_parser": 7.5,  # the grammar, below the dispatch that uses it
    "optcoord.launcher": 8.5,  # the executable: signals handled, then the command line
    "optcoord.__main__": 8.75,  # `python -m optcoord`: the launcher
    "optcoord": 9,  # the public facade (lazy names), imported by scripts only
}


def layer(module: str) -> str:
    """The longest RANKS key that is ``module`` or a package above it."""
    parts = module.split(".")
    for k in range(len(parts), 0, -1):
        name = ".".join(parts[:k])
        if name in RANKS:
            return name
    raise KeyError(module)


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports(path: Path) -> set[str]:
    """Every module imported anywhere in the file (function-level imports included)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [f"{node.module}.{a.name}" for a in node.names]
            if not all(is_module(n) for n in names):  # `from pkg import sub` imports sub only
                out.add(node.module)
            out.update(names)
        elif isinstance(node, ast.ImportFrom) and node.level:
            raise AssertionError(f"{path}: relative import; use absolute imports")
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m.split(".")[0] in ("optcoord", "verify", "studies")}


def is_module(name: str) -> bool:
    """Whether ``name`` is a module or package of this repository."""
    base = ROOT.joinpath(*name.split("."))
    return base.with_suffix(".py").exists() or (base / "__init__.py").exists()


SOURCES = sorted(p for pkg in ("optcoord", "verify", "studies") for p in (ROOT / pkg).rglob("*.py"))


def upward_imports(path: Path) -> list[str]:
    me = module_name(path)
    mine = layer(me)
    bad = []
    for target in sorted(imports(path)):
        try:
            theirs = layer(target)
        except KeyError:
            continue  # `from optcoord.x import name` adds "optcoord.x.name"; x itself is listed
        if theirs == mine or me == "optcoord":
            continue
        if theirs == "optcoord" and target != "optcoord":
            continue  # a submodule path resolved to the facade only through a missing key
        if RANKS[theirs] >= RANKS[mine]:
            bad.append(f"{me} ({mine}) imports {target} ({theirs})")
    return bad


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: module_name(p))
def test_no_upward_import(path):
    assert upward_imports(path) == []


def test_every_module_has_a_layer():
    unplaced = [module_name(p) for p in SOURCES if layer(module_name(p)) == "optcoord"]
    assert unplaced == ["optcoord"], f"modules outside every layer: {unplaced}"


def test_the_check_fails_on_an_upward_import(tmp_path, monkeypatch):
    planted = ROOT / "optcoord" / "model" / "planted_for_test.py"
    monkeypatch.setattr(Path, "read_text", lambda self: "from optcoord.jobs.pi import run_pi\n")
    assert upward_imports(planted) == [
        "optcoord.model.planted_for_test (optcoord.model) imports optcoord.jobs.pi (optcoord.jobs)",
        "optcoord.model.planted_for_test (optcoord.model) imports optcoord.jobs.pi.run_pi "
        "(optcoord.jobs)",
    ]
    monkeypatch.setattr(Path, "read_text", lambda self: "import optcoord.optimal.lq_oracles\n")
    sibling = ROOT / "optcoord" / "consensus" / "planted_for_test.py"
    assert upward_imports(sibling) == [
        "optcoord.consensus.planted_for_test (optcoord.consensus) imports "
        "optcoord.optimal.lq_oracles (optcoord.optimal)"
    ]


VERIFY_MODULES = sorted(module_name(p) for p in (ROOT / "verify").glob("*.py"))

_PROBE = """
import importlib, json, sys
for name in {names!r}:
    importlib.import_module(name)
print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in ('optcoord', 'studies'))))
"""


def loaded_by(names: list[str]) -> list[str]:
    """The optcoord/studies modules a fresh interpreter has loaded after importing ``names``."""
    out = subprocess.run(
        [sys.executable, "-c", _PROBE.format(names=names)],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    )
    return json.loads(out.stdout)


def test_verify_imports_nothing_of_optcoord_transitively():
    assert len(VERIFY_MODULES) >= 8
    assert loaded_by(VERIFY_MODULES) == []


def test_the_independence_probe_sees_a_transitive_import():
    # the probe is not vacuous: a module known to pull optcoord in is reported
    assert "optcoord.errors" in loaded_by(["optcoord.model.network"])


# The optimality study compares the iterates of its own bases (several per example), which the
# optimality job does not take as options yet: it still calls the comparison directly.
STILL_DIRECT = {
    "studies/_common.py": {"optcoord.jobs.optimality", "optcoord.jobs.optimality.compare_iterates"}
}


def test_the_command_line_the_campaign_and_the_studies_reach_jobs_through_the_registry():
    """One registry (:data:`optcoord.jobs.registry.JOBS`): the command line, the campaign
    engine and the studies import it and no job module, so a job's steps and its ``holds`` are
    the same for all of them."""
    from optcoord.jobs.registry import JOBS

    users = [
        ROOT / "optcoord" / "cli.py",
        *sorted((ROOT / "optcoord" / "campaign").glob("*.py")),
        *sorted((ROOT / "studies").glob("*.py")),
    ]
    for path in users:
        named = {m for m in imports(path) if m.startswith("optcoord.jobs")}
        registry = {"optcoord.jobs.registry", "optcoord.jobs.registry.JOBS"}
        allowed = registry | STILL_DIRECT.get(str(path.relative_to(ROOT)), set())
        assert named <= allowed, (path.name, sorted(named))
    assert any("optcoord.jobs.registry" in imports(p) for p in users)
    for name, job in JOBS.items():
        assert job.name == name
        for step in ("prepare", "run", "write", "summary", "lines"):
            assert callable(getattr(job, step)), (name, step)


def test_no_module_imports_one_that_imports_it_back():
    """No import circles inside a package, not even for type checking: a circle means two
    modules split by length rather than by concept."""
    graph: dict[str, set[str]] = {}
    paths = [p for tree in ("optcoord", "verify") for p in (ROOT / tree).rglob("*.py")]
    for path in paths:
        graph[module_name(path)] = set()
    for path in paths:
        name = module_name(path)
        for imported in imports(path):
            while imported and imported not in graph:
                imported = imported.rpartition(".")[0]
            if imported and imported != name:
                graph[name].add(imported)
    packages = {name for name in graph if (ROOT / name.replace(".", "/") / "__init__.py").exists()}

    def reach(start: str) -> set[str]:
        seen, todo = set(), [start]
        while todo:
            for nxt in graph[todo.pop()] - packages:  # a package's lazy facade is no circle
                if nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
        return seen

    circles = sorted(name for name in graph if name not in packages and name in reach(name))
    assert circles == []
