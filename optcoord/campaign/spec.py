"""Campaign files (docs/campaigns.md): what to draw, which jobs to run, how many seeds.

A campaign is a ``[campaign]`` table (``seeds``, optionally a base ``problem`` file), a
``[generator]`` of random switching networks (unless a base problem is given) and one or more
``[[methods]]``.  :func:`load_campaign` validates everything before any work; every failure is
a :class:`~optcoord.errors.SpecError` naming the file and the key.  A task is the pure function
of (campaign, method, seed) that :mod:`optcoord.campaign.tasks` runs.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from optcoord.errors import did_you_mean
from optcoord.io.documents import read_document
from optcoord.io.problem_applications import any_problem, problem_kind
from optcoord.io.problem_values import ValueReader

__all__ = [
    "FAMILIES",
    "JOBS",
    "MAX_LABEL",
    "Campaign",
    "Method",
    "campaign_from_dict",
    "load_campaign",
]

FAMILIES = ("erdos_renyi", "k_out", "ring_chords", "geometric")
"""Graph families of the generator."""

JOBS = ("synth_gains", "check_completeness", "pi", "optimality", "formation", "coverage")
"""Jobs a method may run."""

MAX_LABEL = 200
"""Characters of a method's ``label`` (printable ones only: it names the method in the summary's
tables and figures)."""

_SCHEMA: Mapping[str, frozenset[str]] = {
    "": frozenset({"campaign", "generator", "methods"}),
    "campaign": frozenset({"seeds", "problem", "name", "initial"}),
    "generator": frozenset(
        {"family", "agents", "p", "matrices", "dwell", "delay", "initial", "horizon", "complete"}
    ),
    "methods": frozenset(
        {"job", "theorem", "objective", "horizon", "window", "method", "basis", "label"}
    ),
}

_METHOD_KEYS = {
    "synth_gains": {"theorem", "objective", "horizon"},
    "check_completeness": {"window"},
    "pi": {"method", "basis"},
    "optimality": {"method", "basis"},
    "formation": {"horizon"},
    "coverage": set(),
}


@dataclass(frozen=True)
class Method:
    """One job with its settings; ``label`` reads ``synth_gains theorem=1 objective=report``."""

    job: str
    settings: Mapping[str, Any]
    label: str


@dataclass(frozen=True)
class Campaign:
    """A validated campaign file.

    Attributes
    ----------
    seeds : int
    methods : tuple of Method
    generator : mapping or None
        The ``[generator]`` table with defaults filled in; None with a base problem.
    problem : dict or None
        The base problem file's parsed contents (validated as a problem file).
    initial : (lo, hi) or None
        With a base problem: redraw every agent's scalar initial state uniformly per seed (a
        formation's or a coverage's robots: their poses, x and y uniform in the range, the
        heading uniform in [-pi, pi)).
    source : str
    digest : str
        SHA-256 of the campaign's canonical JSON (with the base problem's contents): the
        identity a results folder is bound to.
    """

    seeds: int
    methods: tuple[Method, ...]
    generator: Mapping[str, Any] | None
    problem: dict[str, Any] | None
    initial: tuple[float, float] | None
    source: str
    name: str = ""
    digest: str = field(default="")


def load_campaign(path: str | Path) -> Campaign:
    """Read and validate a campaign file (``.toml`` or ``.json``)."""
    data = read_document(path)
    return campaign_from_dict(data, source=str(path), base=Path(path).parent)


def campaign_from_dict(data: Any, *, source: str = "<dict>", base: Path | None = None) -> Campaign:
    """A campaign from parsed file contents; ``base`` resolves a relative ``problem`` path."""
    return _Reader(source, _SCHEMA).campaign(data, base or Path("."))


class _Reader(ValueReader):
    def campaign(self, data: Any, base: Path) -> Campaign:
        top = self.table(data, "", "")
        table = self.table(top.get("campaign"), "campaign", "campaign")
        if "seeds" not in table:
            raise self.fail("campaign.seeds", "missing: how many draws")
        seeds = self.integer(table["seeds"], "campaign.seeds", minimum=1)
        self.within("campaign_tasks", seeds, "campaign.seeds", "seeds")
        problem, generator, initial = None, None, None
        if "problem" in table:
            if "generator" in top:
                raise self.fail("generator", "give a base `campaign.problem` or a [generator]")
            problem = self.base_problem(table["problem"], base)
            if "initial" in table:
                initial = self.range_of(table["initial"], "campaign.initial", minimum=None)
        elif "generator" in top:
            generator = self.generator(top["generator"])
        else:
            raise self.fail("generator", "missing: a [generator] or a base `campaign.problem`")
        raw = top.get("methods")
        if not isinstance(raw, list) or not raw:
            raise self.fail("methods", "expected one or more [[methods]] tables")
        methods = tuple(self.method(m, i) for i, m in enumerate(raw))
        if generator is not None and generator["matrices"] > 1:
            fixed = [i for i, m in enumerate(methods) if m.job in ("pi", "optimality")]
            if fixed:
                raise self.fail(
                    f"methods[{fixed[0]}].job",
                    "pi and optimality need one fixed matrix: set generator.matrices = 1",
                )
        kind = "network" if problem is None else problem_kind(problem)
        for i, m in enumerate(methods):
            wants = m.job if m.job in ("formation", "coverage") else "network"
            if wants != kind:
                raise self.fail(
                    f"methods[{i}].job",
                    f"{m.job} runs on a {wants} problem, and the campaign's problems are "
                    f"{kind} problems",
                )
        labels = [m.label for m in methods]
        if len(set(labels)) != len(labels):
            raise self.fail("methods", "two methods have the same label: give each a `label`")
        self.within("campaign_tasks", seeds * len(methods), "campaign.seeds", "tasks")
        canonical = json.dumps(
            {
                "seeds": seeds,
                "methods": [[m.job, dict(m.settings), m.label] for m in methods],
                "generator": generator,
                "problem": problem,
                "initial": initial,
            },
            sort_keys=True,
        )
        digest = hashlib.sha256(canonical.encode()).hexdigest()
        name = self.text(table["name"], "campaign.name") if "name" in table else ""
        name = name or Path(self.source).stem
        return Campaign(seeds, methods, generator, problem, initial, self.source, name, digest)

    def text(self, value: Any, at: str) -> str:
        """A name shown in the summary: a non-empty string of printable characters."""
        if not isinstance(value, str) or not value.strip():
            raise self.fail(at, "expected a non-empty string")
        if len(value) > MAX_LABEL or not value.isprintable():
            raise self.fail(
                at,
                f"expected at most {MAX_LABEL} printable characters (no control characters such "
                "as NUL, tab or newline)",
            )
        return value

    def base_problem(self, value: Any, base: Path) -> dict[str, Any]:
        if not isinstance(value, str):
            raise self.fail("campaign.problem", "expected the path of a problem file")
        path = base / value
        if not path.is_file():
            raise self.fail("campaign.problem", f"no problem file at {path}")
        contents: dict[str, Any] = read_document(path)
        any_problem(contents, source=str(path))  # validated here, with its own key paths
        return contents

    def range_of(self, value: Any, key: str, *, minimum: float | None = 0.0) -> tuple[float, float]:
        pair = self.array(value, key, [2])
        lo, hi = float(pair[0]), float(pair[1])
        if lo > hi or (minimum is not None and lo < minimum):
            floor = "" if minimum is None else f" >= {minimum:g}"
            raise self.fail(key, f"expected [low, high] with low <= high{floor}")
        return lo, hi

    def generator(self, value: Any) -> dict[str, Any]:
        g = self.table(value, "generator", "generator")
        family = g.get("family", "erdos_renyi")
        if family not in FAMILIES:
            hint = did_you_mean(family, FAMILIES)
            raise self.fail("generator.family", f"{hint}expected one of {', '.join(FAMILIES)}")
        agents = self.integer(g.get("agents", 8), "generator.agents", minimum=2)
        self.within("dense_agents", agents, "generator.agents", "agents")
        p = self.number(g.get("p", 0.3), "generator.p", minimum=0.0)
        if family == "k_out":
            k = self.integer(g.get("p", 2), "generator.p", minimum=1)
            if k >= agents:
                raise self.fail("generator.p", f"k_out needs k < agents ({agents}), got {k}")
        elif family != "geometric" and p > 1:
            raise self.fail("generator.p", f"expected a probability in [0, 1], got {p:g}")
        dwell = self.range_of(g.get("dwell", [0.1, 0.3]), "generator.dwell")
        if dwell[0] <= 0:
            raise self.fail("generator.dwell", "dwell times must be > 0 seconds")
        return {
            "family": family,
            "agents": agents,
            "p": p,
            "matrices": self.integer(g.get("matrices", 4), "generator.matrices", minimum=1),
            "dwell": list(dwell),
            "delay": list(self.range_of(g.get("delay", [0.0, 0.0]), "generator.delay")),
            "initial": list(
                self.range_of(g.get("initial", [-1.0, 1.0]), "generator.initial", minimum=None)
            ),
            "horizon": self.number(
                g.get("horizon", 20.0), "generator.horizon", minimum=0.0, strict=True
            ),
            "complete": self.boolean(g.get("complete", True), "generator.complete"),
        }

    def method(self, value: Any, i: int) -> Method:
        at = f"methods[{i}]"
        m = self.table(value, at, "methods")
        job = m.get("job")
        if job not in JOBS:
            hint = did_you_mean(job, JOBS)
            raise self.fail(f"{at}.job", f"{hint}expected one of {', '.join(JOBS)}")
        extra = sorted(set(m) - _METHOD_KEYS[job] - {"job", "label"})
        if extra:
            raise self.fail(f"{at}.{extra[0]}", f"not a setting of {job}")
        from optcoord.consensus.names import OBJECTIVES
        from optcoord.optimal.names import BASES

        settings: dict[str, Any] = {}
        for key, choices in (
            ("theorem", (1, 2)),
            ("objective", OBJECTIVES),
            ("method", ("model", "data")),
            ("basis", BASES),
        ):
            if key in m:
                if m[key] not in choices or isinstance(m[key], bool):
                    names = " or ".join(map(str, choices))
                    raise self.fail(f"{at}.{key}", f"expected {names}")
                settings[key] = m[key]
        if "horizon" in m:
            settings["horizon"] = self.number(
                m["horizon"], f"{at}.horizon", minimum=0.0, strict=True
            )
        if "window" in m:
            settings["window"] = self.integer(m["window"], f"{at}.window", minimum=1)
        label = " ".join([job, *(f"{k}={v}" for k, v in sorted(settings.items()))])
        if "label" in m:
            label = self.text(m["label"], f"{at}.label")
        return Method(job, settings, label)
