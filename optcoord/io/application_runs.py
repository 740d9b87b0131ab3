"""The run directory of ``optcoord formation`` and ``optcoord coverage``: ``NAME.json`` (the
summary and every verdict), ``NAME.png`` (the figure) and ``poses.npz``, a record
(docs/records.md) of the robots' poses, written whole or not at all.

The record's states are the poses (x, y, theta) of every robot at the run's samples; its inputs
are the unicycle inputs (v, w) that move each sample's pose to the next along a straight step,
``v = (dx cos th + dy sin th) / dt``, ``w = wrap(dth) / dt`` (the last sample repeats the one
before).  The learning and checking tools read it like any record.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from optcoord.io.figures import figure_png
from optcoord.io.records import write_record
from optcoord.io.staged_output import staged_directory, write_json
from optcoord.model.records import Record

__all__ = ["pose_record", "write_application_run"]


def pose_record(t: ArrayLike, poses: ArrayLike, source: str) -> Record:
    """The record of poses (T, N, 3) at times (T,) (see the module docstring); samples at a
    repeated time are dropped."""
    times = np.asarray(t, dtype=np.float64)
    q = np.asarray(poses, dtype=np.float64)
    keep = np.r_[True, np.diff(times) > 0]
    times, q = times[keep], q[keep]
    dt = np.diff(times)[:, None]
    step = np.diff(q, axis=0)
    th = q[:-1, :, 2]
    v = (step[..., 0] * np.cos(th) + step[..., 1] * np.sin(th)) / dt
    w = np.angle(np.exp(1j * step[..., 2])) / dt
    inputs: NDArray[np.float64] = np.stack([v, w], axis=-1)
    inputs = np.concatenate([inputs, inputs[-1:]], axis=0)
    return Record.from_arrays(times, q, inputs, source=source)


def write_application_run(
    directory: str | Path,
    name: str,
    summary: dict[str, Any],
    t: ArrayLike,
    poses: ArrayLike,
    figure: Figure,
) -> None:
    """Write ``name``.json, ``name``.png and poses.npz into ``directory``, whole or not at
    all."""
    record = pose_record(t, poses, f"{directory}/poses.npz")
    png = figure_png(figure)
    with staged_directory(directory) as stage:
        write_json(stage / f"{name}.json", summary, null_non_finite=True)
        (stage / f"{name}.png").write_bytes(png)
        write_record(stage / "poses.npz", record)
