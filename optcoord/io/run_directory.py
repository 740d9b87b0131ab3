"""The run directory of ``optcoord synth gains``: a documented contract (docs/run-directory.md).

``run.npz`` holds at least

* ``t`` (T,): sample times (the event-driven breakpoints: x is linear between them);
* ``x`` (T, N, n): states at those times;
* ``switch_times`` (K,): the instants t_k;
* ``alpha`` (K, N, N): the gains used on [t_k, t_{k+1});

and, written by optcoord, ``matrix_index`` (K,) and ``matrices`` (K, N, N), S(t_k).
``run.json`` holds at least ``theorem``, ``objective``, ``final_state``, ``spread_final``
(max - min over agents, per coordinate) and the verdicts ``gain_conditions`` and ``lyapunov``
as ``Verdict.to_dict()``.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from optcoord.errors import SpecError

__all__ = ["REQUIRED_ARRAYS", "RunData", "read_run"]

REQUIRED_ARRAYS = ("t", "x", "switch_times", "alpha")

MAX_RUN_BYTES = 1 << 30
"""The largest uncompressed ``run.npz`` read (1 GiB): a larger archive is refused unread."""


@dataclass(frozen=True)
class RunData:
    """The arrays of a run directory, validated."""

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    switch_times: NDArray[np.float64]
    alpha: NDArray[np.float64]
    info: dict[str, Any]
    info_path: str = "run.json"


def read_run(directory: str | Path, n_agents: int) -> RunData:
    """Read and validate ``run.npz`` (and ``run.json`` when present) of a run directory.

    The archive is inspected before anything is unpacked: its members' uncompressed sizes
    must add up to at most :data:`MAX_RUN_BYTES`; object arrays (pickles) are refused; every
    array must hold finite real numbers of the documented shapes, with at least two samples.

    Raises
    ------
    SpecError
        Naming the file and the array that is missing or malformed.
    """
    path = Path(directory) / "run.npz"
    name = str(path)
    arrays = _load(path, name)
    for key in REQUIRED_ARRAYS:
        if key not in arrays:
            raise SpecError(name, key, f"missing array (needs {', '.join(REQUIRED_ARRAYS)})")
        if np.iscomplexobj(arrays[key]):
            raise SpecError(name, key, "expected real numbers (found complex values)")
        if not np.issubdtype(arrays[key].dtype, np.number):
            raise SpecError(name, key, "expected numbers")
        if not np.all(np.isfinite(arrays[key])):
            raise SpecError(name, key, "expected finite numbers (found NaN or inf)")
    t, x = arrays["t"].astype(float), arrays["x"].astype(float)
    tk, alpha = arrays["switch_times"].astype(float), arrays["alpha"].astype(float)
    x = x[:, :, None] if x.ndim == 2 else x
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) < 0) or t[0] < 0:
        raise SpecError(name, "t", "expected at least two non-decreasing times >= 0, shape (T,)")
    if x.ndim != 3 or x.shape[0] != t.size or x.shape[1] != n_agents:
        raise SpecError(name, "x", f"expected shape ({t.size}, {n_agents}, n), got {x.shape}")
    if tk.ndim != 1 or tk.size == 0 or np.any(np.diff(tk) <= 0) or tk[0] < 0:
        raise SpecError(name, "switch_times", "expected increasing times >= 0, shape (K,), K >= 1")
    if alpha.shape != (tk.size, n_agents, n_agents):
        raise SpecError(
            name, "alpha", f"expected shape ({tk.size}, {n_agents}, {n_agents}), got {alpha.shape}"
        )
    meta = Path(directory) / "run.json"
    info = _info(meta) if meta.exists() else {}
    return RunData(t=t, x=x, switch_times=tk, alpha=alpha, info=info, info_path=str(meta))


def _load(path: Path, name: str) -> dict[str, NDArray[Any]]:
    """The arrays of ``run.npz``, after checking the archive's declared sizes."""
    try:
        with zipfile.ZipFile(path) as archive:
            members = archive.infolist()
    except FileNotFoundError:
        raise SpecError(name, "", "missing: a run directory needs run.npz") from None
    except (OSError, zipfile.BadZipFile) as exc:
        raise SpecError(name, "", f"not a readable .npz file ({exc})") from exc
    total = sum(m.file_size for m in members)
    if total > MAX_RUN_BYTES:
        big = max(members, key=lambda m: m.file_size)
        raise SpecError(
            name,
            big.filename.removesuffix(".npy"),
            f"the archive unpacks to {total / 2**20:.0f} MiB, above the limit of "
            f"{MAX_RUN_BYTES / 2**20:.0f} MiB: refused unread",
        )
    arrays: dict[str, NDArray[Any]] = {}
    try:
        with np.load(path, allow_pickle=False) as data:
            for key in data.files:
                try:
                    arrays[key] = np.asarray(data[key])
                except (ValueError, EOFError, zlib.error) as exc:
                    what = (
                        "object arrays (pickles) are refused"
                        if "allow_pickle" in str(exc)
                        else "not a readable array"
                    )
                    raise SpecError(name, key, f"{what} ({exc})") from exc
    except (OSError, zipfile.BadZipFile) as exc:
        raise SpecError(name, "", f"not a readable .npz file ({exc})") from exc
    return arrays


def _info(meta: Path) -> dict[str, Any]:
    try:
        info = json.loads(meta.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
        raise SpecError(str(meta), "", f"not valid JSON ({exc})") from exc
    if not isinstance(info, dict):
        raise SpecError(str(meta), "", "expected a JSON object")
    return info
