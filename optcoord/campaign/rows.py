"""The campaign's result rows: their columns, the Parquet parts they are written in and the
table they are read back as (``results/part-*.parquet``, a :func:`pyarrow.dataset.dataset`).

Row columns (docs/campaigns.md): ``key``, ``seed``, ``method``, ``job``, ``status``,
``holds`` (every verdict of the task holds); for sign consensus the four kinds of answer apart:
``trusted`` (the simulation's trust: the run is a solution of its closed loop), ``hypotheses``
(the theorem's gain conditions hold at every instant), ``reached`` (its conclusion: consensus
reached, the final spread - the largest over coordinates of max_l x_l - min_l x_l - at most
1e-6 (1 + initial spread)), ``proof_points`` (the proof's points (a) monotone extremes and (b)
contraction (18)-(19) hold on the simulated run), ``proof_genuine_failure`` (a Theorem 1 run
whose proof points fail: genuine Filippov solutions through its tied extremes break point (a) or
step (21), :func:`verify.filippov.check_tied_extremes`, so the proof's step fails, not only the
simulated solution); ``margin`` (sign consensus: the independent
checker's smallest ``B_l - sum_j alpha_lj`` over agents and instants, in gain units, negative
exactly when ``hypotheses`` is false; optimality: the largest relative epsilon-Nash gap of the
last iterate),
``spread_final``, ``spread_half`` (the spread at half the horizon: a run still contracting
at its end has spread_final < spread_half), ``t_converged`` (the first time the spread is
within that tolerance; NaN if never), ``seconds``, ``dwell_max``, ``delay``, ``message``
and ``verdicts`` (the verdicts as JSON).
"""

from __future__ import annotations

import math
import time
import uuid
from pathlib import Path
from typing import Any

from optcoord.errors import SpecError
from optcoord.io.staged_output import write_files

__all__ = [
    "COLUMNS",
    "PART_ROWS",
    "PART_SECONDS",
    "PartWriter",
    "error_row",
    "finished_keys",
    "read_results",
    "schema",
]

COLUMNS = (
    "key",
    "seed",
    "method",
    "job",
    "status",
    "holds",
    "trusted",
    "hypotheses",
    "reached",
    "proof_points",
    "proof_genuine_failure",
    "margin",
    "spread_final",
    "spread_half",
    "t_converged",
    "seconds",
    "dwell_max",
    "delay",
    "message",
    "verdicts",
)
"""The columns of every result row, in order."""

PART_ROWS = 200
"""Rows per Parquet part (a part is also written every ``PART_SECONDS``)."""

PART_SECONDS = 5.0


def schema() -> Any:
    import pyarrow as pa

    text = {"key", "method", "job", "status", "message", "verdicts"}
    flags = {"holds", "trusted", "hypotheses", "reached", "proof_points", "proof_genuine_failure"}
    fields = []
    for name in COLUMNS:
        if name in text:
            kind = pa.string()
        elif name in flags:
            kind = pa.bool_()
        elif name == "seed":
            kind = pa.int64()
        else:
            kind = pa.float64()
        fields.append(pa.field(name, kind))
    return pa.schema(fields)


def read_results(out_dir: str | Path) -> Any:
    """The campaign's results as a pyarrow Table (empty when none)."""
    import pyarrow as pa
    import pyarrow.dataset as ds

    folder = Path(out_dir) / "results"
    if not folder.is_dir():
        return schema().empty_table()
    parts = sorted(folder.glob("part-*.parquet"))
    for part in parts:  # a FIFO planted among the parts would block the reader
        if not part.is_file() or part.is_symlink():
            raise SpecError(
                str(part), "", "expected a results part (a regular file) optcoord wrote"
            )
    if not parts:
        return schema().empty_table()
    try:
        return ds.dataset([str(p) for p in parts], format="parquet", schema=schema()).to_table()
    except (pa.ArrowException, OSError) as exc:
        raise SpecError(str(folder), "", f"a results part cannot be read ({exc})") from None


def finished_keys(out_dir: str | Path) -> set[str]:
    """Keys of the rows already written."""
    return set(read_results(out_dir).column("key").to_pylist())


class PartWriter:
    """Buffers rows and writes them as whole Parquet parts (``PART_ROWS`` rows, or every
    ``PART_SECONDS``), each under a fresh name then renamed: a part is whole or absent."""

    def __init__(self, out_dir: Path) -> None:
        self.folder = out_dir / "results"
        self.rows: list[dict[str, Any]] = []
        self.last = time.monotonic()

    def add(self, row: dict[str, Any]) -> None:
        self.rows.append(row)
        if len(self.rows) >= PART_ROWS or time.monotonic() - self.last >= PART_SECONDS:
            self.flush()

    def flush(self) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.last = time.monotonic()
        if not self.rows:
            return
        table = pa.Table.from_pylist([{c: r[c] for c in COLUMNS} for r in self.rows], schema())
        name = f"part-{time.time_ns()}-{uuid.uuid4().hex[:8]}.parquet"
        buffer = pa.BufferOutputStream()
        pq.write_table(table, buffer)
        # written whole under a fresh O_EXCL name, then renamed: a part is whole or absent
        write_files({self.folder / name: buffer.getvalue().to_pybytes()}, result=False)
        self.rows = []


def error_row(key: str, seed: int, method: str, job: str, message: str = "") -> dict[str, Any]:
    """A row of status ``error``: nothing holds, no number measured (NaN), ``message`` why.

    A task starts from it and fills in what it measured; the engine writes it as it is for a
    task it could not run (its worker died too often, ...)."""
    flags = dict.fromkeys(("holds", "trusted", "hypotheses", "reached", "proof_points"), False)
    numbers = ("margin", "spread_final", "spread_half", "t_converged", "seconds")
    return {
        "key": key,
        "seed": int(seed),
        "method": method,
        "job": job,
        "status": "error",
        **flags,
        "proof_genuine_failure": False,
        **dict.fromkeys((*numbers, "dwell_max", "delay"), math.nan),
        "message": message[:2000],
        "verdicts": "{}",
    }
