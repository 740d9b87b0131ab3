"""The fuzz's other inputs: text-level faults of problem files, records (NPZ and CSV), run
directories and campaign files (shared by ``tests/test_fuzz_inputs.py`` and
``benchmarks/fuzz_inputs.py``, as :mod:`fuzz_cases`).

Each generator draws ``(kind, payload)``; :func:`run_file_case` writes the payload where the
command would read it and runs the reader: :func:`~optcoord.io.problem_file.load_problem` and
each command's validation for problem text, :func:`~optcoord.io.records.read_record`,
:func:`~optcoord.io.run_directory.read_run`, :func:`~optcoord.campaign.spec.load_campaign` and
the resume check of a campaign folder.  Anything but the project's own errors is a failure.
"""

from __future__ import annotations

import io
import json
import tempfile
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
from fuzz_cases import AWKWARD, FUZZ_LIMITS, SEEDS, mutate_bytes, run_case
from hypothesis import strategies as st

from optcoord.campaign.engine import _bind
from optcoord.campaign.spec import load_campaign
from optcoord.errors import OptcoordError
from optcoord.io.examples import example_path
from optcoord.io.records import read_record
from optcoord.io.run_directory import read_run
from optcoord.limits import using

LOOK_ALIKES = {"x": "\uff58", "a": "\u0430", "e": "\u0435", "o": "\u03bf", "1": "\U0001d7cf"}
"""ASCII letters and the non-ASCII letters that look like them (fullwidth, Cyrillic, Greek,
mathematical)."""

FORMULAS = ["=1+1", "=cmd|' /C calc'!A0", "@SUM(A1)", "+1", "-1e3", '"1,2"', '""', "1\r\n2"]
"""CSV fields that spreadsheets treat as formulas, and quoting that splits or merges fields."""


TEXT_FAULTS = ("bom", "crlf", "nul", "table twice", "datetime", "look-alike", "utf16")


@st.composite
def problem_text(draw: Any) -> tuple[str, bytes]:
    """A seed's text with one to three text-level faults: a BOM, CRLF lines, NUL bytes, a table
    given twice, a datetime for a number, look-alike letters, UTF-16 (applied last)."""
    name = draw(st.sampled_from(sorted(SEEDS)))
    text = SEEDS[name]
    faults = draw(st.lists(st.sampled_from(TEXT_FAULTS), min_size=1, max_size=3, unique=True))
    prefix = ""
    for fault in sorted(faults, key=TEXT_FAULTS.index):
        if fault == "bom":
            prefix = "\ufeff"
        elif fault == "crlf":
            text = text.replace("\n", "\r\n")
        elif fault == "nul":
            at = draw(st.integers(0, len(text)))
            text = text[:at] + "\0" + text[at:]
        elif fault == "table twice":
            start = text.find("[network]")
            block = text[start : text.find("\n[", start + 1)] if start >= 0 else "[network]\n"
            text = text + "\n" + block + "\n"
        elif fault == "datetime":
            value = draw(st.sampled_from(["1979-05-27T07:32:00Z", "1979-05-27", "07:32:00"]))
            key = draw(st.sampled_from(["dwell", "horizon", "R", "count", "t0", "seeds"]))
            text = text.replace(f"{key} = ", f"{key} = {value} #", 1)
        elif fault == "look-alike":
            letter = draw(st.sampled_from(sorted(LOOK_ALIKES)))
            at = draw(st.integers(0, len(text)))
            text = text[:at] + text[at:].replace(letter, LOOK_ALIKES[letter], 1)
        else:
            return ".toml", (prefix + text).encode("utf-16")
    return ".toml", (prefix + text).encode()


def _record_arrays() -> dict[str, Any]:
    t = np.tile(np.linspace(0.0, 1.0, 6), 2)
    return {
        "t": t,
        "x": np.linspace(-1, 1, t.size * 3).reshape(t.size, 3, 1),
        "u": np.linspace(1, -1, t.size * 3).reshape(t.size, 3, 1),
        "episode": np.repeat([0, 1], 6),
    }


ODD_ARRAYS = st.sampled_from(
    [
        np.array([object(), 1], dtype=object),  # a pickle
        np.array([1 + 2j, 3]),
        np.array([True, False]),
        np.array(["2020-01-01", "2021-01-01"], dtype="datetime64[D]"),
        np.array([1.0, 2.0], dtype=np.float16),
        np.array([(1, 2.0)], dtype=[("a", "i4"), ("b", "f8")]),
        np.array([1.0, 2.0], dtype=">f8"),
        np.array(5.0),
        np.zeros((0, 3, 1)),
        np.zeros((2, 0)),
        np.full((12, 3, 1), np.nan),
        np.full(12, np.inf),
        np.zeros((12, 3, 1, 2)),
        np.array(["a", "b"]),
        np.arange(12, dtype=np.uint8),
        np.array([[1.0], [2.0]], order="F"),
    ]
)


def _npz_bytes(arrays: dict[str, Any]) -> bytes:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return buffer.getvalue()


def _mutate_bytes(draw: Any, raw: bytes) -> bytes:
    return mutate_bytes(draw, raw, ("flip", "insert", "delete", "truncate"), 3)


@st.composite
def npz_arrays(draw: Any, base: dict[str, Any]) -> bytes:
    """An archive of ``base``'s arrays with array-level or byte-level faults."""
    arrays = dict(base)
    if draw(st.booleans()):
        for _ in range(draw(st.integers(1, 2))):
            key = draw(st.sampled_from([*sorted(arrays), "extra"]))
            action = draw(st.sampled_from(["odd", "delete", "reshape"]))
            if action == "odd":
                arrays[key] = draw(ODD_ARRAYS)
            elif action == "delete":
                arrays.pop(key, None)
            elif key in arrays:
                arrays[key] = np.ravel(arrays[key])
        return _npz_bytes(arrays)
    return _mutate_bytes(draw, _npz_bytes(arrays))


@st.composite
def records(draw: Any) -> tuple[str, bytes]:
    """A record file: NPZ (array or byte faults) or CSV (formulas, quoting, huge fields, ragged
    rows, BOM, CRLF, NUL)."""
    if draw(st.booleans()):
        return ".npz", draw(npz_arrays(_record_arrays()))
    lines = ["episode,t,agent,x0,u0"] + [
        f"{e},{t / 5:g},{a},{0.1 * a:g},{-0.1 * a:g}"
        for e in (0, 1)
        for t in range(6)
        for a in (0, 1)
    ]
    for _ in range(draw(st.integers(1, 3))):
        row = draw(st.integers(0, len(lines) - 1))
        fields = lines[row].split(",")
        action = draw(st.sampled_from(["formula", "huge", "ragged", "drop", "text"]))
        column = draw(st.integers(0, len(fields) - 1))
        if action == "formula":
            fields[column] = draw(st.sampled_from(FORMULAS))
        elif action == "huge":
            fields[column] = '"' + "9" * draw(st.sampled_from([1000, 140_000])) + '"'
        elif action == "ragged":
            fields = fields[: draw(st.integers(0, len(fields)))]
        elif action == "drop":
            fields = []
        else:
            fields[column] = draw(st.text(max_size=6))
        lines[row] = ",".join(fields)
    text = "\n".join(lines) + "\n"
    wrap = draw(st.sampled_from(["", "bom", "crlf", "nul"]))
    if wrap == "crlf":
        text = text.replace("\n", "\r\n")
    raw = text.encode("utf-8", "surrogatepass")
    if wrap == "bom":
        raw = b"\xef\xbb\xbf" + raw
    if wrap == "nul":
        raw = raw.replace(b",", b",\0", 1)
    return ".csv", raw


def _run_arrays() -> dict[str, Any]:
    t = np.linspace(0.0, 0.3, 4)
    return {
        "t": t,
        "x": np.linspace(-1, 1, 12).reshape(4, 3, 1),
        "switch_times": np.array([0.0, 0.1, 0.2]),
        "matrix_index": np.array([0, 1, 2]),
        "alpha_links": np.array([[0, 1, 0], [1, 0, 2], [2, 2, 1]]),
        "alpha_values": np.array([0.5, 0.25, 0.125]),
    }


RUN_JSON = json.dumps({"theorem": 1, "objective": "report", "final_state": [[0.0]] * 3})


@st.composite
def run_directories(draw: Any) -> tuple[bytes, bytes]:
    """``(run.npz, run.json)`` with faults in either."""
    npz = draw(npz_arrays(_run_arrays()))
    meta = RUN_JSON.encode()
    if draw(st.booleans()):
        data = json.loads(RUN_JSON)
        data[draw(st.sampled_from(["theorem", "objective", "final_state", "x"]))] = draw(AWKWARD)
        meta = json.dumps(data, allow_nan=True).encode()
    if draw(st.booleans()):
        meta = _mutate_bytes(draw, meta)
    return npz, meta


CAMPAIGN = example_path("campaign_small.toml").read_text()


@st.composite
def campaigns(draw: Any) -> tuple[bytes, bytes]:
    """``(campaign file, campaign.json of a folder to resume)``, mutated; the second is None for
    the folder of the same campaign."""
    data = tomllib.loads(CAMPAIGN)
    section = draw(st.sampled_from(["campaign", "generator", "methods", "none"]))
    if section == "none":
        pass
    elif section == "methods":
        method = data["methods"][draw(st.integers(0, len(data["methods"]) - 1))]
        method[draw(st.sampled_from(["job", "theorem", "objective", "label", "horizon"]))] = draw(
            AWKWARD
        )
    else:
        keys = [*sorted(data[section]), "problem", "name"]
        data[section][draw(st.sampled_from(keys))] = draw(AWKWARD)
    text = json.dumps(data, allow_nan=True).encode()
    if draw(st.integers(0, 3)) == 0:
        text = _mutate_bytes(draw, text)
    other = json.dumps({"digest": "0" * 64, "source": "c.toml"}).encode()
    # None: the folder of this very campaign (resumed)
    stamp = draw(st.sampled_from([None, other, b"[1, 2]", b"{", b'{"digest": 5}', b"\xff\xfe{"]))
    return text, stamp


def run_file_case(kind: str, payload: Any) -> str:
    """Write one case where its command would read it and run the reader; ``"refused"`` or
    ``"accepted"``.  Raises whatever escapes the project's own errors."""
    if kind == "problem text":
        return run_case(*payload)
    with tempfile.TemporaryDirectory() as tmp, using(FUZZ_LIMITS):
        folder = Path(tmp)
        try:
            if kind == "record":
                suffix, raw = payload
                (folder / f"rec{suffix}").write_bytes(raw)
                read_record(folder / f"rec{suffix}")
            elif kind == "run directory":
                (folder / "run.npz").write_bytes(payload[0])
                (folder / "run.json").write_bytes(payload[1])
                read_run(folder, 3)
            else:
                (folder / "c.json").write_bytes(payload[0])
                campaign = load_campaign(folder / "c.json")
                stamp = folder / "out" / "campaign.json"
                if payload[1] is None:
                    _bind(campaign, folder / "out")  # a new folder, then resumed
                else:
                    (folder / "out").mkdir()
                    stamp.write_bytes(payload[1])
                _bind(campaign, folder / "out")
        except OptcoordError:
            return "refused"
        return "accepted"


FILE_KINDS = {
    "problem text": problem_text(),
    "record": records(),
    "run directory": run_directories(),
    "campaign": campaigns(),
}
"""Each kind's generator, by the name :func:`run_file_case` takes."""
