"""Mutated problem files and the check that no input escapes the project's own errors.

Shared by ``tests/test_fuzz_inputs.py`` (a fixed-seed, bounded run in the suite) and
``benchmarks/fuzz_inputs.py`` (the long run).  The seeds are every shipped example and every
TOML snippet of the README and docs/.  A case is mutated either *structurally* (the parsed
tables: a value replaced by an awkward one, a key deleted or added, a list grown or emptied)
or *byte-wise* (bytes flipped, inserted, deleted, duplicated); it is then loaded, and each
command's validation is run on what loads: ``check completeness``'s verdict, ``synth gains``'s
:func:`~optcoord.jobs.synth_gains.prepare_sign_consensus`, ``pi``'s
:func:`~optcoord.jobs.pi.prepare_pi`.  Anything but an :class:`~optcoord.errors.OptcoordError`
or :class:`~verify.inputs.InvalidInput` is a failure.
"""

from __future__ import annotations

import copy
import json
import re
import tempfile
import tomllib
from pathlib import Path
from typing import Any

from hypothesis import strategies as st

from optcoord.errors import OptcoordError
from optcoord.io.documents import read_document
from optcoord.io.problem_applications import any_problem, problem_kind
from optcoord.io.problem_file import load_problem
from optcoord.jobs.pi import prepare_pi
from optcoord.jobs.registry import JOBS
from optcoord.jobs.synth_gains import prepare_sign_consensus
from optcoord.limits import Limits, using
from verify.completeness import check_sequence
from verify.inputs import InvalidInput

ROOT = Path(__file__).parents[1]

FUZZ_LIMITS = Limits(agents=64, matrices=64, instants=20_000, horizon=1e4)
"""Tighter limits for fuzzing, so that a mutated size costs milliseconds, not minutes: the
limits themselves are what is being exercised."""


def seeds() -> dict[str, str]:
    """Name -> TOML text of every shipped example and documented snippet."""
    out = {p.name: p.read_text() for p in sorted((ROOT / "optcoord" / "examples").glob("*.toml"))}
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for k, block in enumerate(re.findall(r"```toml\n(.*?)```", doc.read_text(), re.S)):
            try:
                tomllib.loads(block)
            except tomllib.TOMLDecodeError:
                continue  # a fragment, not a whole file
            out[f"{doc.name}#{k}"] = block
    return out


SEEDS = seeds()

AWKWARD = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, 1, -1, 2**31, 2**63, 10**18, 10**400, 9**999]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e308, -1e308, 5e-324, 1e-300, 1e-310, -1e-310, -0.0, -5.0]),
    st.booleans(),
    st.text(max_size=30),
    st.sampled_from(
        [
            "x/0",
            "1e400*x1",
            "((9**999)**999)**999",
            "exp(1000)*x1",
            "-" * 500 + "x1",
            "(" * 300 + "x1" + ")" * 300,
            "__import__('os')",
            "x1[0]",
            "x1[99]",
            "0,\u00b2",
            "",
            "(x1+1)**(999*999)",
            "(x1+x2+1)**1000",
            "\uff58" + "1",
            "\U0001d465" + "1",
            "\u0445" + "1",
            "label\x00",
            "$x^$",
            "x" * 1000,
        ]
    ),
    st.sampled_from([[[1], [1, 2]], [[]], [[[]]], [[1, 0], [1]]]),
    st.lists(st.integers(-2, 3), max_size=6),
    st.lists(st.lists(st.integers(0, 1), max_size=4), max_size=4),
    st.dictionaries(st.text(max_size=8), st.integers(), max_size=3),
    st.none(),
).map(copy.deepcopy)  # a fresh copy: a mutation must never change the sampled constants


def _paths(value: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path into nested dicts and lists."""
    out = [prefix]
    if isinstance(value, dict):
        for k, v in value.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            out += _paths(v, (*prefix, i))
    return out


def _at(value: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        value = value[p]
    return value


@st.composite
def structural(draw: Any) -> tuple[str, Any]:
    """A seed's tables with one to three structural mutations; ``(name, data)``."""
    name = draw(st.sampled_from(sorted(SEEDS)))
    data = tomllib.loads(SEEDS[name])
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(data)
        path = draw(st.sampled_from(paths))
        if not path:
            continue
        parent, key = _at(data, path[:-1]), path[-1]
        action = draw(st.sampled_from(["replace", "delete", "grow", "empty", "add"]))
        if action == "replace":
            parent[key] = draw(AWKWARD)
        elif action == "delete":
            del parent[key]
        elif action == "grow" and isinstance(parent[key], list) and parent[key]:
            parent[key] = parent[key] * draw(st.integers(2, 40))
        elif action == "empty":
            parent[key] = [] if isinstance(parent[key], list) else {}
        elif action == "add" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=10))] = draw(AWKWARD)
    return name, data


@st.composite
def bytewise(draw: Any) -> tuple[str, bytes]:
    """A seed's bytes with one to four byte-level mutations; ``(name, bytes)``."""
    name = draw(st.sampled_from(sorted(SEEDS)))
    return name, mutate_bytes(
        draw, SEEDS[name].encode(), ("flip", "insert", "delete", "duplicate"), 4
    )


def mutate_bytes(draw: Any, raw: bytes, actions: tuple[str, ...], most: int) -> bytes:
    """``raw`` with one to ``most`` byte-level mutations drawn from ``actions`` (a flip of an
    empty string becomes the last action: ``duplicate`` or ``truncate``)."""
    out = bytearray(raw)
    for _ in range(draw(st.integers(1, most))):
        at = draw(st.integers(0, max(len(out) - 1, 0)))
        action = draw(st.sampled_from(actions))
        if action == "flip" and out:
            out[at] ^= 1 << draw(st.integers(0, 7))
        elif action == "insert":
            out[at:at] = draw(st.binary(min_size=1, max_size=8))
        elif action == "delete":
            del out[at : at + draw(st.integers(1, 16))]
        elif actions[-1] == "duplicate":
            out[at:at] = out[at : at + draw(st.integers(1, 64))] * draw(st.integers(1, 20))
        else:
            del out[at:]
    return bytes(out)


def to_text(data: Any) -> tuple[str, bytes]:
    """A mutated table as a file: JSON (TOML cannot hold every mutation, e.g. None)."""
    return ".json", json.dumps(data, allow_nan=True).encode()


def run_case(suffix: str, content: bytes) -> str:
    """Load one case and run each command's validation; ``"refused"`` or ``"accepted"``.

    Raises whatever escapes the project's own errors: the failure the fuzz looks for.
    """
    with tempfile.TemporaryDirectory() as tmp, using(FUZZ_LIMITS):
        path = Path(tmp) / f"case{suffix}"
        path.write_bytes(content)
        try:
            data = read_document(path)
            kind = problem_kind(data)
            if kind != "network":  # a [formation] or [coverage] file: its reader and job
                job = JOBS[kind]
                job.prepare(any_problem(data, source=str(path)), {})
                return "accepted"
            problem = load_problem(path)
        except OptcoordError:
            return "refused"
        net = problem.network
        try:
            check_sequence(net.sparse_matrices(), window=problem.window, periodic=net.periodic)
        except (OptcoordError, InvalidInput):
            pass
        if problem.agents:
            try:
                prepare_sign_consensus(problem)
            except OptcoordError:
                pass
            if problem.cost is not None:
                try:
                    prepare_pi(problem)
                except OptcoordError:
                    pass
        return "accepted"
