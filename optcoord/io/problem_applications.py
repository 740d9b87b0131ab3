"""The ``[formation]`` and ``[coverage]`` problem files (docs/problem-files.md).

A formation file has a ``[network]`` (read as in every problem file), a ``[formation]`` table
and, for the sign law, an optional ``[gains]`` table; a coverage file has a ``[coverage]``
table alone.  ``optcoord formation``, ``optcoord coverage`` and ``optcoord robotarium`` read
them; every failure is a :class:`~optcoord.errors.SpecError` naming the file and the key.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from optcoord.errors import DimensionError
from optcoord.io.documents import read_document
from optcoord.io.problem_file import SCHEMA, ProblemReader, problem_from_dict
from optcoord.io.problem_values import kind
from optcoord.model.applications import (
    COVERAGE_LAWS,
    FORMATION_LAWS,
    NAMED_SHAPES,
    CoverageProblem,
    FormationProblem,
    regular_polygon,
)
from optcoord.model.problem import MultiagentProblem

__all__ = [
    "APPLICATION_SCHEMA",
    "MAX_REGION_VERTICES",
    "any_problem",
    "coverage_from_dict",
    "formation_from_dict",
    "is_coverage",
    "is_formation",
    "load_coverage",
    "load_formation",
    "problem_kind",
]

APPLICATION_SCHEMA: Mapping[str, frozenset[str]] = {
    **SCHEMA,
    "": frozenset({"network", "formation", "gains", "coverage"}),
    "formation": frozenset(
        {
            "law",
            "shape",
            "size",
            "offsets",
            "initial",
            "start",
            "velocity",
            "heading",
            "horizon",
            "radius",
            "informed",
            "sample_time",
            "a2",
            "observer_margin",
        }
    ),
    "coverage": frozenset(
        {
            "region",
            "initial",
            "law",
            "density",
            "comm_range",
            "sensing_range",
            "gain",
            "sample_time",
            "offset",
            "max_steps",
            "epsilon",
            "a2",
        }
    ),
}
"""The keys allowed in each table of a formation or coverage file."""

_MAX_STEPS = 1_000_000
"""The most sampling steps a coverage file may ask for."""
MAX_REGION_VERTICES = 10_000
"""The most vertices of a coverage region (checking that it is simple costs V^2)."""


def is_formation(data: Any) -> bool:
    """Whether parsed file contents describe a formation (a ``formation`` table at the top)."""
    return isinstance(data, Mapping) and "formation" in data


def is_coverage(data: Any) -> bool:
    """Whether parsed file contents describe a coverage deployment."""
    return isinstance(data, Mapping) and "coverage" in data


def problem_kind(data: Any) -> str:
    """``formation``, ``coverage`` or ``network`` (every other problem file)."""
    return "formation" if is_formation(data) else "coverage" if is_coverage(data) else "network"


def any_problem(
    data: Any, *, source: str = "<dict>"
) -> FormationProblem | CoverageProblem | MultiagentProblem:
    """The problem of parsed file contents, by its kind (:func:`problem_kind`)."""
    kind = problem_kind(data)
    if kind == "formation":
        return formation_from_dict(data, source=source)
    if kind == "coverage":
        return coverage_from_dict(data, source=source)
    return problem_from_dict(data, source=source)


def load_formation(path: str | Path) -> FormationProblem:
    """Read a ``.toml`` or ``.json`` formation file (size-checked like every problem file)."""
    return formation_from_dict(read_document(path), source=str(path))


def load_coverage(path: str | Path) -> CoverageProblem:
    """Read a ``.toml`` or ``.json`` coverage file."""
    return coverage_from_dict(read_document(path), source=str(path))


def formation_from_dict(data: Any, *, source: str = "<dict>") -> FormationProblem:
    """A formation problem from the parsed contents of a formation file."""
    return _ApplicationReader(source, APPLICATION_SCHEMA).formation(data)


def coverage_from_dict(data: Any, *, source: str = "<dict>") -> CoverageProblem:
    """A coverage problem from the parsed contents of a coverage file."""
    return _ApplicationReader(source, APPLICATION_SCHEMA).coverage(data)


class _ApplicationReader(ProblemReader):
    def _top(self, data: Any, name: str, allowed: set[str]) -> Mapping[str, Any]:
        top = self.table(data, "", "")
        if name not in top:
            raise self.fail(name, f"missing: a {name} file has a [{name}] table")
        extra = sorted(set(top) - allowed)
        if extra:
            raise self.fail(
                extra[0], f"not part of a {name} file (its tables: {', '.join(sorted(allowed))})"
            )
        return self.table(top[name], name, name)

    def formation(self, data: Any) -> FormationProblem:
        # Long on purpose: every key of [formation] checked in one pass, each error naming it.
        table = self._top(data, "formation", {"network", "formation", "gains"})
        top = self.table(data, "", "")
        if "network" not in top:
            raise self.fail("network", "missing: a formation file needs the robots' [network]")
        network, _, _ = self.network(top["network"])
        n = network.n_agents
        law = self._choice(table.get("law", "sign"), "formation.law", FORMATION_LAWS)
        offsets, shape = self._shape(table, n)
        initial = self._poses(table, "formation.initial", n)
        start = self._vector(table, "start", 2)
        velocity = self._vector(table, "velocity", 2)
        heading = self.number(table.get("heading", 0.0), "formation.heading")
        horizon = self.number(
            table.get("horizon", 30.0), "formation.horizon", minimum=0, strict=True
        )
        self.within("horizon", horizon, "formation.horizon", "horizon (seconds)")
        positive = {
            k: self.number(table.get(k, d), f"formation.{k}", minimum=0.0, strict=True)
            for k, d in (("radius", 0.1), ("sample_time", 0.1), ("a2", 0.2))
        }
        margin = self.number(
            table.get("observer_margin", 0.5), "formation.observer_margin", minimum=0, strict=True
        )
        informed = self._informed(table.get("informed", [0]), n)
        gains = self.gains(top["gains"], n) if "gains" in top else {}
        if law == "sign":
            if gains.get("theorem", 1) != 1 or network.delay_bound > 0:
                raise self.fail(
                    "gains.theorem" if "theorem" in gains else "network.delay",
                    "the formation's sign law runs under Theorem 1: no delays",
                )
        elif "gains" in top:
            raise self.fail("gains", "the chained law sets its own observer gains (no [gains])")
        elif not np.any(velocity):
            raise self.fail(
                "formation.velocity",
                "the chained law follows a moving leader: give a non-zero velocity",
            )
        return FormationProblem(
            network=network,
            law=law,
            offsets=offsets,
            shape=shape,
            initial=initial,
            start=start,
            velocity=velocity,
            heading=heading,
            horizon=horizon,
            radius=positive["radius"],
            gains=gains,
            informed=informed,
            sample_time=positive["sample_time"],
            a2=positive["a2"],
            observer_margin=margin,
            source=self.source,
        )

    def coverage(self, data: Any) -> CoverageProblem:
        from optcoord.apps.coverage_geometry import Polygon

        table = self._top(data, "coverage", {"coverage"})
        if "region" not in table:
            raise self.fail("coverage.region", "missing: the region's vertices [[x, y], ...]")
        raw = table["region"]
        if isinstance(raw, list) and len(raw) > MAX_REGION_VERTICES:
            raise self.fail("coverage.region", f"at most {MAX_REGION_VERTICES} vertices")
        vertices = self.array(raw, "coverage.region", [None, 2])
        try:
            region = Polygon(vertices)
        except DimensionError as exc:
            raise self.fail("coverage.region", str(exc).removeprefix("polygon: ")) from None
        if "initial" not in table:
            raise self.fail("coverage.initial", "missing: the robots' poses [[x, y, theta], ...]")
        initial = self._poses(table, "coverage.initial", None)
        law = self._choice(table.get("law", "gradient"), "coverage.law", COVERAGE_LAWS)
        density = None
        if "density" in table:
            density = self.expression(table["density"], "coverage.density", frozenset({"x", "y"}))
        ranges = {
            k: self.number(table[k], f"coverage.{k}", minimum=0.0, strict=True)
            if k in table
            else np.inf
            for k in ("comm_range", "sensing_range")
        }
        if np.isfinite(ranges["sensing_range"]) and (law != "gradient" or not region.convex):
            raise self.fail(
                "coverage.sensing_range",
                "a sensing range needs the gradient law and a convex region",
            )
        values = {
            k: self.number(table.get(k, d), f"coverage.{k}", minimum=0.0, strict=True)
            for k, d in (("gain", 1.0), ("sample_time", 0.1), ("offset", 0.1), ("epsilon", 1e-12))
        }
        a2 = self.number(table.get("a2", 0.5), "coverage.a2", minimum=0.0, strict=True)
        steps = self.integer(table.get("max_steps", 2000), "coverage.max_steps", minimum=1)
        if steps > _MAX_STEPS:
            raise self.fail("coverage.max_steps", f"expected at most {_MAX_STEPS}, got {steps}")
        return CoverageProblem(
            region=region.vertices,
            initial=initial,
            law=law,
            density=density,
            comm_range=ranges["comm_range"],
            sensing_range=ranges["sensing_range"],
            max_steps=steps,
            a2=a2,
            source=self.source,
            **values,
        )

    # -- values ---------------------------------------------------------------------------------
    def _choice(self, value: Any, key: str, names: tuple[str, ...]) -> str:
        if value not in names:
            raise self.fail(key, f"expected one of {', '.join(names)}, got {value!r}")
        return str(value)

    def _vector(self, table: Mapping[str, Any], key: str, size: int) -> np.ndarray:
        if key not in table:
            return np.zeros(size)
        return self._bounded(self.array(table[key], f"formation.{key}", [size]), f"formation.{key}")

    def _bounded(self, values: np.ndarray, key: str) -> np.ndarray:
        """Coordinates whose products do not overflow (distances, areas, cells)."""
        from optcoord.apps.coverage_geometry import MAX_COORDINATE

        if values.size and float(np.abs(values).max()) > MAX_COORDINATE:
            raise self.fail(key, f"expected numbers within +-{MAX_COORDINATE:g}")
        return values

    def _poses(self, table: Mapping[str, Any], key: str, n: int | None) -> np.ndarray:
        name = key.rpartition(".")[2]
        if name not in table:
            raise self.fail(key, f"missing: {n or 'the'} robots' poses [[x, y, theta], ...]")
        poses = self._bounded(self.array(table[name], key, [n, 3]), key)
        if poses.shape[0] == 0:
            raise self.fail(key, "expected at least one robot")
        # every robot's cell, or every robot's sign terms, reads every other robot: dense work
        self.within("dense_agents", poses.shape[0], key, "robots")
        gaps = np.linalg.norm(poses[:, None, :2] - poses[None, :, :2], axis=-1)
        same = np.argwhere(np.triu(gaps == 0, 1))
        if same.size:
            i, j = (int(v) for v in same[0])
            raise self.fail(key, f"robots {i} and {j} start at the same point")
        return poses

    def _shape(self, table: Mapping[str, Any], n: int) -> tuple[np.ndarray, str]:
        if ("shape" in table) == ("offsets" in table):
            raise self.fail("formation.shape", "give exactly one of `shape` or `offsets`")
        if "offsets" in table:
            if "size" in table:
                raise self.fail("formation.size", "only used with a named `shape`")
            offsets = self.array(table["offsets"], "formation.offsets", [n, 2])
            return self._bounded(offsets, "formation.offsets"), "offsets"
        name = table["shape"]
        names = [*NAMED_SHAPES, "polygon"]
        if name not in names:
            raise self.fail(
                "formation.shape",
                f"expected one of {', '.join(names)}, got {_shown(name)}",
            )
        vertices = NAMED_SHAPES.get(name, n)
        if vertices != n:
            raise self.fail(
                "formation.shape",
                f"a {name} has {vertices} vertices and the network has {n} robots",
            )
        size = self.number(table.get("size", 1.0), "formation.size", minimum=0, strict=True)
        return self._bounded(regular_polygon(n, size), "formation.size"), str(name)

    def _informed(self, value: Any, n: int) -> tuple[int, ...]:
        key = "formation.informed"
        if not isinstance(value, list) or not value:
            raise self.fail(key, "expected a non-empty list of robot indices")
        out = []
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < n:
                raise self.fail(f"{key}[{i}]", f"expected a robot index in 0..{n - 1}")
            out.append(v)
        if len(set(out)) != len(out):
            raise self.fail(key, "expected distinct robot indices")
        return tuple(out)


def _shown(value: Any) -> str:
    return repr(value) if isinstance(value, str) else kind(value)
