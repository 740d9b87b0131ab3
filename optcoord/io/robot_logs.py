"""Robot logs as records: ROS 2 bags (sqlite3 or MCAP storage) and MCAP files (docs/records.md).

A robot logs each signal on its own topic at its own times; a record needs every agent's states
and inputs at common times.  A **mapping file** (TOML or JSON) says where each number comes
from::

    dt = 0.01            # the common sampling period (default: the coarsest signal's)
    stamp = "log"        # "log": the time the message was logged; "header": its header.stamp

    [[signal]]
    topic = "/robot0/odom"
    field = "pose.pose.position.x"   # attribute path in the message; "data[2]" indexes arrays
    agent = 0
    state = 0                        # or: input = 0

Every state and input of every agent (agents 0..N-1, states 0..n-1, inputs 0..m-1) is mapped
exactly once.  A network with a leader maps the leader's states too, ``agent = "leader"`` with
``state = 0..n-1`` (a leader has no input): they become the record's ``x0``.

**Resampling rule**: the common times run from the latest first sample of any signal to the
earliest last one, every ``dt``; each signal is interpolated linearly between its
two nearest samples (no extrapolation).  The result is one episode of a
:class:`~optcoord.model.records.Record`, checked as every record is.

ROS 2 bags are read with ``rosbags`` (its ROS 2 Humble type store; messages in CDR), MCAP
files with ``mcap``: a channel in CDR with a ``ros2msg`` schema is decoded by ``rosbags`` from
the schema the file carries, a channel in JSON by the standard library.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from optcoord import limits
from optcoord.errors import SpecError
from optcoord.io.documents import read_document
from optcoord.model.records import Record, from_arrays

__all__ = ["LEADER", "Signal", "is_robot_log", "read_mapping", "read_robot_log"]

FloatArray = NDArray[np.float64]

_FIELD = re.compile(
    r"^[A-Za-z_][A-Za-z0-9_]*(\[[0-9]+\])?(\.[A-Za-z_][A-Za-z0-9_]*(\[[0-9]+\])?)*$"
)


LEADER = -1
"""``Signal.agent`` of the leader's states (``agent = "leader"`` in a mapping file)."""


@dataclass(frozen=True)
class Signal:
    """One mapped number: ``field`` of the messages on ``topic`` is agent ``agent``'s state
    (``kind`` ``"state"``) or input (``"input"``) number ``index``; agent :data:`LEADER` is the
    leader."""

    topic: str
    field: str
    agent: int
    kind: str
    index: int


def is_robot_log(path: str | Path) -> bool:
    """A ROS 2 bag (a folder with ``metadata.yaml``) or an MCAP file (``.mcap``)."""
    p = Path(path)
    return (p.is_dir() and (p / "metadata.yaml").is_file()) or p.suffix.lower() == ".mcap"


def read_mapping(path: str | Path) -> tuple[list[Signal], float | None, str]:
    """The signals, ``dt`` (None: the coarsest signal's period) and ``stamp`` of a mapping file.

    Raises
    ------
    SpecError
        Naming the file, the key and what was expected.
    """
    name = str(path)
    data = read_document(path)
    dt = data.get("dt")
    if dt is not None and not (isinstance(dt, int | float) and 0 < dt < float("inf")):
        raise SpecError(name, "dt", f"expected a number of seconds > 0, got {dt!r}")
    stamp = data.get("stamp", "log")
    if stamp not in ("log", "header"):
        raise SpecError(name, "stamp", f'expected "log" or "header", got {stamp!r}')
    entries = data.get("signal")
    if not isinstance(entries, list) or not entries:
        raise SpecError(name, "signal", "expected a list of [[signal]] tables")
    signals = [_signal(name, k, entry) for k, entry in enumerate(entries)]
    return signals, None if dt is None else float(dt), stamp


def _signal(name: str, k: int, entry: Any) -> Signal:
    key = f"signal[{k}]"
    if not isinstance(entry, dict):
        raise SpecError(name, key, "expected a table")
    topic, field = entry.get("topic"), entry.get("field")
    if not isinstance(topic, str) or not topic:
        raise SpecError(name, f"{key}.topic", "expected a topic name")
    if not isinstance(field, str) or not _FIELD.match(field):
        raise SpecError(name, f"{key}.field", 'expected a field path such as "pose.position.x"')
    kinds = [kind for kind in ("state", "input") if kind in entry]
    if len(kinds) != 1:
        raise SpecError(name, key, "expected exactly one of `state` or `input`")
    agent: Any = entry.get("agent")
    if agent == "leader":
        if kinds[0] != "state":
            raise SpecError(name, f"{key}.input", "the leader has states only, no input")
        agent = LEADER
    elif not _count(agent):
        raise SpecError(
            name, f"{key}.agent", f'expected an integer >= 0 or "leader", got {agent!r}'
        )
    index = entry[kinds[0]]
    if not _count(index):
        raise SpecError(name, f"{key}.{kinds[0]}", f"expected an integer >= 0, got {index!r}")
    return Signal(topic, field, int(agent), kinds[0], int(index))


def _count(value: Any) -> bool:
    """An integer >= 0 (not a boolean)."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def read_robot_log(path: str | Path, mapping: str | Path) -> Record:
    """A robot log as a record, by the mapping file ``mapping`` (module docstring).

    Raises
    ------
    SpecError
        Naming the log or the mapping file: a topic or field that is not there, a state or
        input mapped twice or not at all, signals that share no time.
    """
    signals, dt, stamp = read_mapping(mapping)
    shape = _shape(str(mapping), signals)
    name = str(path)
    limits.require("record_bytes", _log_bytes(Path(path)), f"bytes of {name}")
    samples: dict[str, list[tuple[float, Any]]] = {s.topic: [] for s in signals}
    for topic, time, message in _messages(path, set(samples), stamp):
        samples[topic].append((time, message))
    series = [_series(name, s, samples[s.topic]) for s in signals]
    grid = _grid(name, series, dt)
    limits.require("states", grid.size * shape[0] * shape[1], "state values of the record")
    x = np.zeros((grid.size, shape[0], shape[1]))
    u = np.zeros((grid.size, shape[0], shape[2]))
    leader = np.zeros((grid.size, shape[1]))
    for s, (times, values) in zip(signals, series, strict=True):
        if s.agent == LEADER:
            leader[:, s.index] = np.interp(grid, times, values)
        else:
            target = x if s.kind == "state" else u
            target[:, s.agent, s.index] = np.interp(grid, times, values)
    arrays = {"t": grid - grid[0], "x": x, "u": u}
    if any(s.agent == LEADER for s in signals):
        arrays["x0"] = leader
    return from_arrays(arrays, name)


def _log_bytes(path: Path) -> int:
    """The size of a log: its file, or every file of a bag's folder."""
    if path.is_dir():
        return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
    if not path.is_file():
        raise SpecError(str(path), "", "no such file (an MCAP file, or a ROS 2 bag's folder)")
    return path.stat().st_size


def _shape(name: str, signals: list[Signal]) -> tuple[int, int, int]:
    """(N, n, m) from the mapping, every state and input mapped once (and every state of the
    leader, when it is mapped at all)."""
    n_agents = max(s.agent for s in signals) + 1
    sizes = {
        kind: max((s.index for s in signals if s.kind == kind and s.agent != LEADER), default=-1)
        + 1
        for kind in ("state", "input")
    }
    seen: dict[tuple[int, str, int], str] = {}
    for s in signals:
        slot = (s.agent, s.kind, s.index)
        who = "the leader" if s.agent == LEADER else f"agent {s.agent}"
        if slot in seen:
            raise SpecError(name, "signal", f"{who}'s {s.kind} {s.index} is mapped twice")
        if s.agent == LEADER and s.index >= sizes["state"]:
            raise SpecError(
                name, "signal", f"the leader's state {s.index}: the agents have {sizes['state']}"
            )
        seen[slot] = s.topic
    if any(s.agent == LEADER for s in signals):
        for index in range(sizes["state"]):
            if (LEADER, "state", index) not in seen:
                raise SpecError(name, "signal", f"the leader's state {index} is not mapped")
    for agent in range(n_agents):
        for kind, size in sizes.items():
            for index in range(size):
                if (agent, kind, index) not in seen:
                    raise SpecError(name, "signal", f"agent {agent}'s {kind} {index} is not mapped")
    if sizes["input"] == 0 or sizes["state"] == 0:
        raise SpecError(name, "signal", "a record needs states and inputs")
    return n_agents, sizes["state"], sizes["input"]


def _field(message: Any, path: str) -> float:
    """The number at a dotted field path (``a.b[2].c``) of a decoded message."""
    value = message
    for part in path.split("."):
        attr, _, index = part.partition("[")
        value = value[attr] if isinstance(value, Mapping) else getattr(value, attr)
        if index:
            value = value[int(index[:-1])]
    return float(value)


def _series(
    name: str, signal: Signal, samples: list[tuple[float, Any]]
) -> tuple[FloatArray, FloatArray]:
    """The signal's times (increasing, duplicates refused) and values."""
    if not samples:
        raise SpecError(name, signal.topic, "no message on this topic")
    samples = sorted(samples, key=lambda item: item[0])
    try:
        values = np.array([_field(m, signal.field) for _, m in samples])
    except (AttributeError, KeyError, IndexError, TypeError, ValueError) as exc:
        raise SpecError(
            name, f"{signal.topic}.{signal.field}", f"not a number in the messages ({exc})"
        ) from None
    times = np.array([t for t, _ in samples])
    if np.any(np.diff(times) <= 0):
        raise SpecError(name, signal.topic, "two messages at the same time")
    return times, values


def _grid(name: str, series: list[tuple[FloatArray, FloatArray]], dt: float | None) -> FloatArray:
    """The common times: from the latest first sample to the earliest last one, every dt."""
    start = max(float(times[0]) for times, _ in series)
    end = min(float(times[-1]) for times, _ in series)
    periods = [float(np.median(np.diff(times))) for times, _ in series if times.size > 1]
    step = dt or max(periods, default=0.0)
    if not (step > 0 and end - start >= step):
        raise SpecError(name, "t", "the signals share less than one sampling period of time")
    limits.require("instants", (end - start) / step, "common sampling times of the record")
    return np.asarray(start + step * np.arange(int(np.floor((end - start) / step + 1e-9)) + 1))


def _messages(path: str | Path, topics: set[str], stamp: str) -> Iterator[tuple[str, float, Any]]:
    """(topic, time in seconds, decoded message) of the log's messages on ``topics``."""
    p = Path(path)
    if p.is_dir():
        yield from _bag_messages(p, topics, stamp)
    else:
        yield from _mcap_messages(p, topics, stamp)


def _header_time(message: Any) -> float:
    st = message["header"]["stamp"] if isinstance(message, Mapping) else message.header.stamp
    sec, nanosec = (st["sec"], st["nanosec"]) if isinstance(st, Mapping) else (st.sec, st.nanosec)
    return float(sec) + 1e-9 * float(nanosec)


def _bag_messages(path: Path, topics: set[str], stamp: str) -> Iterator[tuple[str, float, Any]]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            wanted = [c for c in reader.connections if c.topic in topics]
            for conn, logged, raw in reader.messages(connections=wanted):
                message = reader.deserialize(raw, conn.msgtype)
                time = 1e-9 * logged if stamp == "log" else _header_time(message)
                yield conn.topic, time, message
    except Exception as exc:  # rosbags' own errors: a damaged or foreign bag
        if isinstance(exc, SpecError):
            raise
        raise SpecError(str(path), "", f"not a readable ROS 2 bag ({exc})") from None


def _mcap_messages(path: Path, topics: set[str], stamp: str) -> Iterator[tuple[str, float, Any]]:
    from mcap.reader import make_reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    try:
        with path.open("rb") as f:
            for schema, channel, message in make_reader(f).iter_messages(topics=sorted(topics)):
                if channel.message_encoding == "json":
                    decoded: Any = json.loads(message.data)
                elif channel.message_encoding == "cdr" and schema is not None:
                    if schema.name not in store.types:
                        store.register(get_types_from_msg(schema.data.decode(), schema.name))
                    decoded = store.deserialize_cdr(message.data, schema.name)
                else:
                    raise SpecError(
                        str(path), channel.topic, f"unknown encoding {channel.message_encoding!r}"
                    )
                time = 1e-9 * message.log_time if stamp == "log" else _header_time(decoded)
                yield channel.topic, time, decoded
    except SpecError:
        raise
    except Exception as exc:  # mcap's own errors: a damaged or foreign file
        raise SpecError(str(path), "", f"not a readable MCAP file ({exc})") from None
