"""Recorded trajectories of a network: the input of learning from data (docs/records.md).

A record holds sampled states and inputs of the N agents, ``t`` (T,), ``x`` (T, N, n),
``u`` (T, N, m), split into episodes (``episode`` (T,) integers, one contiguous block each),
with the leader's states ``x0`` (T, n) when there is a leader.  Two equivalent files:

* **NPZ** with exactly those arrays (``episode`` and ``x0`` optional);
* **CSV** in long form, one row per agent and sample, header
  ``episode,t,agent,x0,...,x{n-1},u0,...,u{m-1}``; ``agent`` counts from 0; leader rows use
  agent ``-1`` and leave the inputs empty.

:func:`~optcoord.io.records.read_record` validates before any work and raises
:class:`~optcoord.errors.SpecError` naming the file, the array index or CSV row, and what was
expected; :func:`write_record` writes a file whole or not at all.  In a notebook,
:meth:`~optcoord.model.records.Record.from_arrays` builds one from arrays with the same checks.
"""

from __future__ import annotations

import csv
import io
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from optcoord import limits
from optcoord.errors import SpecError
from optcoord.io.documents import decode_text, read_bytes
from optcoord.io.npz import read_npz
from optcoord.io.staged_output import write_files
from optcoord.model.records import Record, from_arrays

__all__ = ["Record", "RecordFile", "check_destination", "read_record", "write_record"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RecordFile:
    """Where a record is: a file (NPZ or CSV), or a robot log (a ROS 2 bag or an MCAP file)
    with the ``mapping`` file that says which topic and field is which state or input
    (:mod:`optcoord.io.robot_logs`)."""

    path: str | Path
    mapping: str | Path | None = None


def read_record(source: str | Path | RecordFile) -> Record:
    """Read and validate a record: NPZ, CSV when the name ends in ``.csv``, or a robot log
    through its mapping (a :class:`RecordFile` with ``mapping``).

    The file's size is bounded by the ``record_bytes`` limit before it is read; NPZ object
    arrays (pickles) are refused.

    Raises
    ------
    SpecError
        Naming the file, the array index or CSV row, and what was expected.
    """
    from optcoord.io.robot_logs import is_robot_log, read_robot_log

    file = source if isinstance(source, RecordFile) else RecordFile(source)
    path, name = file.path, str(file.path)
    if is_robot_log(path):
        if file.mapping is None:
            raise SpecError(
                name, "", "a robot log needs --mapping FILE: which topic is which state or input"
            )
        return read_robot_log(path, file.mapping)
    if file.mapping is not None:
        raise SpecError("command line", "--mapping", "only for a ROS 2 bag or an MCAP file")
    data = read_bytes(path, "record_bytes")
    if name.lower().endswith(".csv"):
        return _from_csv(data, name)
    if not data.startswith(b"PK"):
        raise SpecError(name, "", "not an NPZ file (a CSV record needs the .csv suffix)")
    return from_arrays(read_npz(data, name, "record_bytes"), name)


def _from_csv(data: bytes, name: str) -> Record:
    rows = csv.reader(io.StringIO(decode_text(data, name)))
    try:
        return _rows_to_record(rows, name)
    except csv.Error as exc:  # a field above the csv module's limit, a NUL byte, bad quoting
        raise SpecError(name, f"row {rows.line_num}", f"not a readable CSV row ({exc})") from None


def _rows_to_record(rows: Any, name: str) -> Record:
    # Long on purpose: one pass over the rows, each checked where it is read so that the error
    # names its row.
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
        if agent < -1 or agent >= limits.current().agents:
            raise SpecError(
                name,
                where,
                f"agent {_short(agent)}: expected -1 (the leader) or 0 .. agents - 1, below "
                f"the limit agents = {limits.current().agents}",
            )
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
    return from_arrays(arrays, name)


def check_destination(path: str | Path, *, force: bool = False) -> None:
    """Refuse, before any work, a destination that cannot take a record: a folder, a missing
    parent folder or one that cannot be written in (read-only, no permission: a file is made
    there and removed), or an existing file (unless ``force``)."""
    target = Path(path)
    if not target.name or target.is_dir():
        raise SpecError(str(path), "--out", "expected a file name ending in .npz or .csv")
    if not target.name.lower().endswith((".npz", ".csv")):
        raise SpecError(str(path), "--out", "expected a file name ending in .npz or .csv")
    if not target.parent.is_dir():
        raise SpecError(str(path), "--out", f"the folder {target.parent} does not exist")
    if target.exists() and not force:
        raise SpecError(str(path), "--out", "exists: refusing to overwrite it (use --force)")
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
    except OSError as exc:
        raise SpecError(
            str(path), "--out", f"cannot write in {target.parent} ({exc.strerror or exc})"
        ) from None
    os.close(fd)
    os.unlink(probe)


def write_record(path: str | Path, record: Record, *, force: bool = False) -> None:
    """Write ``record`` to ``path`` (CSV when the name ends in ``.csv``), whole or not at all:
    written beside, then renamed over.  An existing file is kept unless ``force``."""
    target = Path(path)
    check_destination(target, force=force)
    if target.name.lower().endswith(".csv"):
        data = _csv_text(record).encode("utf-8")
    else:
        arrays: dict[str, Any] = {
            "t": record.t,
            "x": record.x,
            "u": record.u,
            "episode": record.episode,
        }
        if record.leader is not None:
            arrays["x0"] = record.leader
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **arrays)
        data = buffer.getvalue()
    write_files({target: data})


def _short(number: int) -> str:
    text = str(number)  # at most 4300 digits: int() of the field refused longer ones
    return text if len(text) <= 20 else f"{text[:8]}...({len(text)} digits)"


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
