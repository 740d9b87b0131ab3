"""The layers import downwards only (docs/architecture.md), and verify/ imports
nothing of optcoord, transitively."""

import ast
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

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
    "optcoord.results": 0.5,  # the shape every result shares (status, success, message)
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
    "optcoord.robotarium": 6.5,  # Robotarium experiments: runs the formation and coverage jobs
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
    monkeypatch.setattr(
        Path, "read_text", lambda self: "import optcoord.optimal.oracles.lq_oracles\n"
    )
    sibling = ROOT / "optcoord" / "consensus" / "planted_for_test.py"
    assert upward_imports(sibling) == [
        "optcoord.consensus.planted_for_test (optcoord.consensus) imports "
        "optcoord.optimal.oracles.lq_oracles (optcoord.optimal)"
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
        assert named <= registry, (path.name, sorted(named))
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


# The types of the two families of optimal-control problems (a network of agents, a game of
# players on one state) and of their LQ forms.
FAMILY_TYPES = {"GameProblem", "MultiagentProblem", "GameOCP", "NetworkOCP", "LQGame", "LQNetwork"}
FAMILY_MODULE = "optcoord/jobs/families.py"


def family_tests(path: Path) -> list[str]:
    """The ``isinstance`` calls of a file that ask for a family's type, as ``file:line``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "isinstance":
            named = {n.id for n in ast.walk(node.args[1]) if isinstance(n, ast.Name)}
            named |= {n.attr for n in ast.walk(node.args[1]) if isinstance(n, ast.Attribute)}
            if named & FAMILY_TYPES:
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    return found


def test_only_the_families_module_tells_a_network_from_a_game():
    """Everything else reads a problem through its protocol (optcoord.optimal.ocp, the LQ
    forms' methods, optcoord.jobs.families)."""
    found = [hit for path in SOURCES for hit in family_tests(path)]
    assert [hit for hit in found if not hit.startswith(FAMILY_MODULE)] == []
    assert found, "the families module decides the family with one isinstance"


def test_the_family_check_sees_a_type_test(monkeypatch):
    planted = ROOT / "optcoord" / "planted_for_test.py"
    source = "if isinstance(p, (GameOCP, int)): pass\nif isinstance(p, m.LQNetwork | float): pass\n"
    monkeypatch.setattr(Path, "read_text", lambda self: source)
    assert family_tests(planted) == [
        "optcoord/planted_for_test.py:1",
        "optcoord/planted_for_test.py:2",
    ]


OPTIMAL_TOPICS = ("model_based", "from_data", "games", "oracles")


def test_the_topics_of_the_optimal_package_import_downwards():
    """optcoord/optimal: the problem and what every solver shares at the top import no topic;
    the topics (model_based, from_data, games, oracles) import each other without circles."""
    root = ROOT / "optcoord" / "optimal"
    edges: dict[str, set[str]] = {t: set() for t in ("core", *OPTIMAL_TOPICS)}
    for path in root.rglob("*.py"):
        rel = path.relative_to(root).parts
        mine = rel[0] if len(rel) > 1 else "core"
        for target in imports(path):
            parts = target.split(".")
            if parts[:2] == ["optcoord", "optimal"] and len(parts) > 2:
                theirs = parts[2] if parts[2] in OPTIMAL_TOPICS else "core"
                if theirs != mine:
                    edges[mine].add(theirs)
    assert edges["core"] == set()

    def reach(start: str) -> set[str]:
        seen, todo = set(), [start]
        while todo:
            for nxt in edges[todo.pop()]:
                if nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
        return seen

    assert [t for t in OPTIMAL_TOPICS if t in reach(t)] == []


def entered_modules(run: Any) -> dict[str, set[str]]:
    """Which repository modules each module calls into while ``run()`` runs (cProfile's
    caller -> callee pairs, by the files of the functions)."""
    import cProfile
    import pstats

    profiler = cProfile.Profile()
    profiler.runcall(run)

    def name(filename: str) -> str | None:
        path = Path(filename)
        if not path.is_absolute() or ROOT not in path.resolve().parents:
            return None
        rel = path.resolve().relative_to(ROOT)
        return module_name(ROOT / rel) if rel.parts[0] in ("optcoord", "verify") else None

    edges: dict[str, set[str]] = {}
    for (file, _, _), (*_, callers) in pstats.Stats(profiler).stats.items():  # type: ignore[attr-defined]
        callee = name(file)
        for caller_file, _, _ in callers:
            caller = name(caller_file)
            if callee and caller and callee != caller:
                edges.setdefault(caller, set()).add(callee)
    return edges


@pytest.mark.parametrize("learned", [False, True], ids=["model", "record"])
def test_a_problem_file_walks_through_at_most_8_modules_in_optimality(tmp_path, capsys, learned):
    """The optimality job's module and the modules it hands the work to (the references, the
    checker, the report, policy iteration or learning, the families): at most 8 - and no job
    module it calls calls another job module."""
    from optcoord.cli import main
    from tests.test_cli_pi import CONVERSE

    path = tmp_path / "converse.toml"
    path.write_text(
        CONVERSE.replace('policy = ["-3*x2"]', 'policy = ["-3*x2"]\ninitial = [0.5, -0.2]')
    )
    argv = ["optimality", str(path), "--out", str(tmp_path / "report")]
    if learned:
        record = tmp_path / "rec.npz"
        assert main(["record", str(path), "--out", str(record), "--horizon", "4"]) == 0
        argv += ["--data", str(record), "--quadrature", "simpson"]
    edges = entered_modules(lambda: main(argv))
    walk = {"optcoord.jobs.optimality"} | edges["optcoord.jobs.optimality"]
    assert len(walk) <= 8, sorted(walk)
    assert "verify.optimality" in walk and "optcoord.io.optimality_report" in walk
    jobs = {m for m in walk if m.startswith("optcoord.jobs.")} - {"optcoord.jobs.optimality"}
    for job in jobs:
        deeper = {m for m in edges.get(job, ()) if m.startswith("optcoord.jobs.")}
        assert deeper <= {"optcoord.jobs.families", "optcoord.jobs.contract"}, (job, deeper)
