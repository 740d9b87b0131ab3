"""Recorded trajectories of a network: the input of learning from data (docs/records.md).

A record holds sampled states and inputs of the N agents, ``t`` (T,), ``x`` (T, N, n),
``u`` (T, N, m), split into episodes (``episode`` (T,) integers, one contiguous block each),
with the leader's states ``x0`` (T, n) when there is a leader.  Two equivalent files:

* **NPZ** with exactly those arrays (``episode`` and ``x0`` optional);
* **CSV** in long form, one row per agent and sample, header
  ``episode,t,agent,x0,...,x{n-1},u0,...,u{m-1}``; ``agent`` counts from 0; leader rows use
  agent ``-1`` and leave the inputs empty.

:func:`read_record` validates before any work and raises
:class:`~optcoord.errors.SpecError` naming the file, the array index or CSV row, and what was
expected; :func:`write_record` writes a file whole or not at all.  In a notebook,
:meth:`Record.from_arrays` builds one from arrays with the same checks.
"""

from __future__ import annotations

import csv
import io
import itertools
import os
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from optcoord.errors import SpecError
from optcoord.io.documents import read_bytes

__all__ = ["ARRAYS", "Record", "read_record", "write_record"]

FloatArray = NDArray[np.float64]

ARRAYS = ("t", "x", "u", "episode", "x0")
"""The arrays of an NPZ record (the last two optional)."""


@dataclass(frozen=True)
class Record:
    """Validated samples of a network (see the module docstring for the meaning of each).

    Attributes
    ----------
    t : (T,) ndarray
    x : (T, N, n) ndarray
    u : (T, N, m) ndarray
    episode : (T,) int64 ndarray
    leader : (T, n) ndarray or None
        ``x0`` of the file.
    source : str
        The file it came from, or ``"<arrays>"``.
    """

    t: FloatArray
    x: FloatArray
    u: FloatArray
    episode: NDArray[np.int64]
    leader: FloatArray | None = None
    source: str = "<arrays>"

    @classmethod
    def from_arrays(
        cls,
        t: ArrayLike,
        x: ArrayLike,
        u: ArrayLike,
        episode: ArrayLike | None = None,
        x0: ArrayLike | None = None,
        *,
        source: str = "<arrays>",
    ) -> Record:
        """A record from arrays, with the checks of :func:`read_record`'s first stage."""
        arrays: dict[str, Any] = {"t": t, "x": x, "u": u}
        if episode is not None:
            arrays["episode"] = episode
        if x0 is not None:
            arrays["x0"] = x0
        return _from_arrays({k: np.asarray(v) for k, v in arrays.items()}, source)

    @property
    def n_agents(self) -> int:
        return int(self.x.shape[1])

    def episodes(self) -> list[slice]:
        """The samples of each episode, in order."""
        cut = np.flatnonzero(np.diff(self.episode)) + 1
        edges = [0, *cut.tolist(), self.t.size]
        return [slice(a, b) for a, b in itertools.pairwise(edges)]

    def check_against(
        self, *, n_agents: int, n_states: int, n_inputs: int, leader: bool, min_samples: int = 2
    ) -> None:
        """Refuse a record that does not fit the problem: agents, state and input sizes, the
        leader, and at least ``min_samples`` samples per episode."""
        got = self.x.shape[1:] + self.u.shape[2:]
        want = (n_agents, n_states, n_inputs)
        if got != want:
            names = ("agents", "states per agent", "inputs per agent")
            i = next(i for i in range(3) if got[i] != want[i])
            key = "x" if i < 2 else "u"
            raise SpecError(
                self.source, key, f"the problem has {want[i]} {names[i]}, the record {got[i]}"
            )
        if leader and self.leader is None:
            raise SpecError(self.source, "x0", "the problem has a leader: the record needs x0")
        for number, part in enumerate(self.episodes()):
            if part.stop - part.start < min_samples:
                raise SpecError(
                    self.source,
                    "episode",
                    f"episode {int(self.episode[part.start])} (the {number + 1}th) has "
                    f"{part.stop - part.start} sample(s); learning needs at least {min_samples}",
                )


def _from_arrays(arrays: dict[str, NDArray[Any]], source: str) -> Record:
    """Shapes, finiteness, episodes and times of a record's arrays."""
    for key in ("t", "x", "u"):
        if key not in arrays:
            raise SpecError(source, key, "missing array (a record needs t, x and u)")
    for key, value in arrays.items():
        if np.iscomplexobj(value) or not np.issubdtype(value.dtype, np.number):
            raise SpecError(source, key, f"expected real numbers, got dtype {value.dtype}")
        bad = np.argwhere(~np.isfinite(value))
        if bad.size:
            raise SpecError(source, f"{key}{bad[0].tolist()}", "expected a finite number")
    t, x, u = (arrays[k].astype(np.float64) for k in ("t", "x", "u"))
    if t.ndim != 1 or t.size < 2:
        raise SpecError(source, "t", f"expected (T,) with T >= 2 samples, got shape {t.shape}")
    size = t.size
    if x.ndim != 3 or x.shape[0] != size:
        raise SpecError(source, "x", f"expected shape ({size}, N, n), got {x.shape}")
    if u.ndim != 3 or u.shape[:2] != x.shape[:2]:
        raise SpecError(source, "u", f"expected shape ({size}, {x.shape[1]}, m), got {u.shape}")
    episode = np.zeros(size, dtype=np.int64)
    if "episode" in arrays:
        raw = arrays["episode"]
        if raw.shape != (size,) or not np.all(raw == np.round(raw)):
            raise SpecError(source, "episode", f"expected {size} integers, got shape {raw.shape}")
        episode = raw.astype(np.int64)
    ids = episode[np.r_[True, np.diff(episode) != 0]]
    if np.unique(ids).size != ids.size:
        again = next(int(e) for i, e in enumerate(ids) if e in ids[:i])
        raise SpecError(source, "episode", f"episode {again} is split: give each one contiguous")
    cut = np.flatnonzero(np.diff(episode) == 0)
    back = cut[np.diff(t)[cut] <= 0]
    if back.size:
        i = int(back[0]) + 1
        raise SpecError(
            source,
            f"t[{i}]",
            f"times must increase within an episode: t[{i}] = {t[i]:g} after {t[i - 1]:g}",
        )
    leader = None
    if "x0" in arrays:
        leader = arrays["x0"].astype(np.float64)
        if leader.shape != (size, x.shape[2]):
            raise SpecError(
                source, "x0", f"expected shape ({size}, {x.shape[2]}), got {leader.shape}"
            )
    extra = sorted(set(arrays) - set(ARRAYS))
    if extra:
        raise SpecError(source, extra[0], f"unknown array (a record holds {', '.join(ARRAYS)})")
    return Record(t, x, u, episode, leader, source)


def read_record(path: str | Path) -> Record:
    """Read and validate a record: NPZ, or CSV when the name ends in ``.csv``.

    The file's size is bounded by the ``record_bytes`` limit before it is read; NPZ object
    arrays (pickles) are refused.

    Raises
    ------
    SpecError
        Naming the file, the array index or CSV row, and what was expected.
    """
    name = str(path)
    data = read_bytes(path, "record_bytes")
    if name.lower().endswith(".csv"):
        return _from_csv(data, name)
    if not data.startswith(b"PK"):
        raise SpecError(name, "", "not an NPZ file (a CSV record needs the .csv suffix)")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as archive:
            arrays = {key: np.asarray(archive[key]) for key in archive.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
        what = "object arrays (pickles) are refused" if "pickle" in str(exc) else "not an NPZ file"
        raise SpecError(name, "", f"{what} ({exc})") from exc
    return _from_arrays(arrays, name)


def _from_csv(data: bytes, name: str) -> Record:
    # Long on purpose: one pass over the rows, each checked where it is read so that the error
    # names its row.
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(name, "", f"not UTF-8 text ({exc})") from exc
    rows = csv.reader(io.StringIO(text))
    header = [h.strip() for h in next(rows, [])]
    if header[:3] != ["episode", "t", "agent"]:
        raise SpecError(name, "row 1", "expected the header episode,t,agent,x0,...,u0,...")
    n = sum(1 for h in header if h.startswith("x"))
    m = sum(1 for h in header if h.startswith("u"))
    want = ["episode", "t", "agent"] + [f"x{i}" for i in range(n)] + [f"u{i}" for i in range(m)]
    if header != want or n == 0 or m == 0:
        raise SpecError(name, "row 1", f"expected the header {','.join(want) or '...'}")
    samples: dict[tuple[int, float], int] = {}
    order: list[tuple[int, float]] = []
    agents: dict[int, dict[int, tuple[list[float], list[float]]]] = {}
    for number, row in enumerate(rows, start=2):
        where = f"row {number}"
        if len(row) != len(header):
            raise SpecError(name, where, f"expected {len(header)} fields, got {len(row)}")
        try:
            episode, agent = int(row[0]), int(row[2])
            t = float(row[1])
            state = [float(v) for v in row[3 : 3 + n]]
            inputs = [float(v) for v in row[3 + n :]] if agent >= 0 else []
        except ValueError as exc:
            raise SpecError(name, where, f"expected numbers ({exc})") from exc
        if agent < -1:
            raise SpecError(name, where, f"agent {agent}: expected -1 (the leader) or >= 0")
        if agent == -1 and any(v.strip() for v in row[3 + n :]):
            raise SpecError(name, where, "a leader row (agent -1) has no inputs: leave them empty")
        if not np.all(np.isfinite(state + inputs + [t])):
            raise SpecError(name, where, "expected finite numbers")
        key = (episode, t)
        if key not in samples:
            samples[key] = len(order)
            order.append(key)
        rows_of = agents.setdefault(samples[key], {})
        if agent in rows_of:
            raise SpecError(
                name, where, f"agent {agent} appears twice at episode {episode}, t = {t:g}"
            )
        rows_of[agent] = (state, inputs)
    if not order:
        raise SpecError(name, "row 2", "no samples")
    count = 1 + max(a for rows_of in agents.values() for a in rows_of)
    has_leader = -1 in agents[0]
    expected = set(range(count)) | ({-1} if has_leader else set())
    for index, key in enumerate(order):
        if set(agents[index]) != expected:
            missing = sorted(expected - set(agents[index]))
            what = f"agent {missing[0]}" if missing else "the leader (agent -1)"
            raise SpecError(
                name,
                f"episode {key[0]}, t = {key[1]:g}",
                f"expected one row per agent 0..{count - 1}"
                + (" and the leader" if has_leader else "")
                + f"; {what} is {'missing' if missing else 'not in every sample'}",
            )
    x = np.array([[agents[i][a][0] for a in range(count)] for i in range(len(order))])
    u = np.array([[agents[i][a][1] for a in range(count)] for i in range(len(order))])
    arrays: dict[str, NDArray[Any]] = {
        "t": np.array([k[1] for k in order]),
        "x": x,
        "u": u,
        "episode": np.array([k[0] for k in order]),
    }
    if has_leader:
        arrays["x0"] = np.array([agents[i][-1][0] for i in range(len(order))])
    return _from_arrays(arrays, name)


def write_record(path: str | Path, record: Record, *, force: bool = False) -> None:
    """Write ``record`` to ``path`` (CSV when the name ends in ``.csv``), whole or not at all:
    written beside, then renamed over.  An existing file is kept unless ``force``."""
    target = Path(path)
    if target.exists() and not force:
        raise SpecError(str(target), "", "exists: refusing to overwrite it (use --force)")
    fd, temp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent or Path("."))
    try:
        with os.fdopen(fd, "wb") as handle:
            if target.name.lower().endswith(".csv"):
                handle.write(_csv_text(record).encode("utf-8"))
            else:
                arrays: dict[str, Any] = {
                    "t": record.t,
                    "x": record.x,
                    "u": record.u,
                    "episode": record.episode,
                }
                if record.leader is not None:
                    arrays["x0"] = record.leader
                np.savez_compressed(handle, **arrays)
        os.replace(temp, target)
    except BaseException:
        Path(temp).unlink(missing_ok=True)
        raise


def _csv_text(record: Record) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    n, m = record.x.shape[2], record.u.shape[2]
    writer.writerow(
        ["episode", "t", "agent"] + [f"x{i}" for i in range(n)] + [f"u{i}" for i in range(m)]
    )
    for k in range(record.t.size):
        head = [int(record.episode[k]), repr(float(record.t[k]))]
        if record.leader is not None:
            writer.writerow([*head, -1, *map(repr, record.leader[k].tolist()), *[""] * m])
        for a in range(record.x.shape[1]):
            writer.writerow(
                [*head, a, *map(repr, record.x[k, a].tolist()), *map(repr, record.u[k, a].tolist())]
            )
    return out.getvalue()
