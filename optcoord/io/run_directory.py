"""The run directory of ``optcoord synth gains``: a documented contract (docs/run-directory.md),
written (:func:`write_run_files`) and read (:func:`read_run`) here, with its names defined once.

``run.npz`` holds at least

* ``t`` (T,): sample times (the event-driven breakpoints: x is linear between them);
* ``x`` (T, N, n): states at those times;
* ``switch_times`` (K,): the instants t_k;
* the gains used on [t_k, t_{k+1}), in one of two forms: ``alpha`` (K, N, N) dense, or
  ``alpha_links`` (E, 3) integer rows ``(k, l, j)`` with ``alpha_values`` (E,) - the sparse
  form optcoord writes, a few numbers per link whatever N;

and, written by optcoord, ``matrix_index`` (K,), the index of S(t_k) in the problem's list.
``run.json`` holds at least ``theorem``, ``objective``, ``final_state``, ``spread_final``
(max - min over agents, per coordinate) and the verdicts ``gain_conditions`` and ``lyapunov``
as ``Verdict.to_dict()``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from optcoord.errors import SpecError
from optcoord.io.documents import open_regular, read_json
from optcoord.io.npz import read_npz
from optcoord.io.staged_output import write_json

__all__ = [
    "ARRAYS_FILE",
    "INFO_FILE",
    "OPTIONAL_ARRAYS",
    "REQUIRED_ARRAYS",
    "SPARSE_GAINS",
    "RunData",
    "read_run",
    "sparse_gains",
    "write_run_files",
]

ARRAYS_FILE = "run.npz"
"""The arrays of a run directory."""

INFO_FILE = "run.json"
"""The run's facts and verdicts."""

REQUIRED_ARRAYS = ("t", "x", "switch_times")
"""Always needed; the gains are ``alpha`` or ``alpha_links`` + ``alpha_values``."""

SPARSE_GAINS = ("alpha_links", "alpha_values")

OPTIONAL_ARRAYS = ("alpha", *SPARSE_GAINS, "matrix_index", "matrices")
"""The other arrays a run directory may hold (``matrices`` (K, N, N), written before the sparse
form, is read and ignored); any array not named here or in ``REQUIRED_ARRAYS`` is refused."""


@dataclass(frozen=True)
class RunData:
    """The arrays of a run directory, validated."""

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    switch_times: NDArray[np.float64]
    alpha: tuple[sp.csr_array, ...]
    info: dict[str, Any]
    info_path: str = INFO_FILE


def read_run(directory: str | Path, n_agents: int) -> RunData:
    """Read and validate ``run.npz`` (and ``run.json`` when present) of a run directory.

    The archive is inspected before anything is unpacked: its members' uncompressed sizes
    must add up to at most the ``record_bytes`` limit (:mod:`optcoord.limits`); object arrays
    (pickles) and arrays not in the contract are refused; ``run.npz`` and ``run.json`` must be
    regular files; every array must hold finite real numbers of the documented shapes, with at
    least two samples.

    Raises
    ------
    SpecError
        Naming the file and the array that is missing or malformed.
    """
    path = Path(directory) / ARRAYS_FILE
    name = str(path)
    arrays = _load(path, name)
    unknown = sorted(set(arrays) - {*REQUIRED_ARRAYS, *OPTIONAL_ARRAYS})
    if unknown:
        raise SpecError(
            name,
            unknown[0],
            "unknown array: expected only t, x, switch_times, the gains (alpha, or alpha_links "
            "and alpha_values) and matrix_index",
        )
    for key in arrays:
        if np.iscomplexobj(arrays[key]):
            raise SpecError(name, key, "expected real numbers (found complex values)")
        if not np.issubdtype(arrays[key].dtype, np.number):
            raise SpecError(name, key, "expected numbers")
        if not np.all(np.isfinite(arrays[key])):
            raise SpecError(name, key, "expected finite numbers (found NaN or inf)")
    missing = [key for key in REQUIRED_ARRAYS if key not in arrays]
    if missing:
        raise SpecError(name, missing[0], "missing array (needs t, x, switch_times and the gains)")
    t, x = arrays["t"].astype(float), arrays["x"].astype(float)
    tk = arrays["switch_times"].astype(float)
    index = arrays.get("matrix_index")
    if index is not None and (
        not np.issubdtype(index.dtype, np.integer) or index.shape != tk.shape
    ):
        raise SpecError(name, "matrix_index", f"expected integers of shape {tk.shape}")
    x = x[:, :, None] if x.ndim == 2 else x
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) < 0) or t[0] < 0:
        raise SpecError(name, "t", "expected at least two non-decreasing times >= 0, shape (T,)")
    if x.ndim != 3 or x.shape[0] != t.size or x.shape[1] != n_agents:
        raise SpecError(name, "x", f"expected shape ({t.size}, {n_agents}, n), got {x.shape}")
    if tk.ndim != 1 or tk.size == 0 or np.any(np.diff(tk) <= 0) or tk[0] < 0:
        raise SpecError(name, "switch_times", "expected increasing times >= 0, shape (K,), K >= 1")
    alpha = _gains(arrays, name, tk.size, n_agents)
    meta = Path(directory) / INFO_FILE
    info = _info(meta) if meta.exists() else {}
    return RunData(t=t, x=x, switch_times=tk, alpha=alpha, info=info, info_path=str(meta))


def _gains(
    arrays: dict[str, NDArray[Any]], name: str, count: int, n: int
) -> tuple[sp.csr_array, ...]:
    """The gains of the K instants, from the dense or the sparse form (exactly one given)."""
    sparse = [key for key in SPARSE_GAINS if key in arrays]
    if "alpha" in arrays and sparse:
        raise SpecError(name, "alpha", "give the gains once: `alpha` or alpha_links + alpha_values")
    if "alpha" in arrays:
        alpha = arrays["alpha"].astype(float)
        if alpha.shape != (count, n, n):
            raise SpecError(name, "alpha", f"expected shape ({count}, {n}, {n}), got {alpha.shape}")
        return tuple(sp.csr_array(a) for a in alpha)
    if len(sparse) < 2:
        key = "alpha" if not sparse else next(k for k in SPARSE_GAINS if k not in arrays)
        raise SpecError(name, key, "missing array (needs `alpha`, or alpha_links + alpha_values)")
    links, values = arrays["alpha_links"], arrays["alpha_values"]
    if not np.issubdtype(links.dtype, np.integer) or links.ndim != 2 or links.shape[1] != 3:
        raise SpecError(
            name, "alpha_links", f"expected integers of shape (E, 3), got {links.shape}"
        )
    if values.shape != (links.shape[0],):
        raise SpecError(
            name, "alpha_values", f"expected shape ({links.shape[0]},), got {values.shape}"
        )
    top = np.array([count, n, n])
    outside = np.flatnonzero(((links < 0) | (links >= top)).any(axis=1))
    if outside.size:
        k, l, j = (int(v) for v in links[outside[0]])
        raise SpecError(
            name,
            "alpha_links",
            f"row {int(outside[0])} is ({k}, {l}, {j}): expected an instant below {count} "
            f"and agents below {n}",
        )
    keys = (links[:, 0] * n + links[:, 1]) * n + links[:, 2]
    if np.unique(keys).size != keys.size:
        raise SpecError(name, "alpha_links", "each (k, l, j) may appear once")
    order = np.argsort(links[:, 0], kind="stable")
    bounds = np.searchsorted(links[order, 0], np.arange(count + 1))
    out = []
    for k in range(count):
        pick = order[bounds[k] : bounds[k + 1]]
        out.append(
            sp.csr_array(
                (values[pick].astype(float), (links[pick, 1], links[pick, 2])), shape=(n, n)
            )
        )
    return tuple(out)


def _load(path: Path, name: str) -> dict[str, NDArray[Any]]:
    """The arrays of ``run.npz``, after checking the archive's declared sizes
    (:func:`~optcoord.io.npz.read_npz`, bounded by the ``record_bytes`` limit)."""
    if not path.exists() and not path.is_symlink():
        raise SpecError(name, "", "missing: a run directory needs run.npz")
    with open_regular(path) as handle:
        return read_npz(handle, name, "record_bytes")


def _info(meta: Path) -> dict[str, Any]:
    info = read_json(meta)
    if not isinstance(info, dict):
        raise SpecError(str(meta), "", "expected a JSON object")
    return info


def sparse_gains(alpha: Sequence[Any]) -> dict[str, NDArray[Any]]:
    """The gains of K instants in the sparse form (module docstring): ``alpha_links`` (E, 3)
    int64 rows ``(k, l, j)`` and ``alpha_values`` (E,)."""
    parts = [sp.coo_array(a) for a in alpha]
    links = np.concatenate(
        [np.zeros((0, 3), dtype=np.int64)]
        + [
            np.column_stack([np.full(c.nnz, k), c.row, c.col]).astype(np.int64)
            for k, c in enumerate(parts)
        ]
    )
    values = np.concatenate([np.zeros(0)] + [np.asarray(c.data, dtype=np.float64) for c in parts])
    links_key, values_key = SPARSE_GAINS
    return {links_key: links, values_key: values}


def write_run_files(
    directory: Path,
    *,
    t: ArrayLike,
    x: ArrayLike,
    switch_times: ArrayLike,
    matrix_index: ArrayLike,
    alpha: Sequence[Any],
    info: dict[str, Any],
) -> None:
    """Write ``run.npz`` and ``run.json`` into ``directory`` (a staged directory: the caller
    commits it whole), in the form :func:`read_run` reads."""
    values = (t, x, switch_times)
    arrays: dict[str, Any] = dict(zip(REQUIRED_ARRAYS, values, strict=True))
    arrays |= {"matrix_index": np.asarray(matrix_index), **sparse_gains(alpha)}
    np.savez_compressed(directory / ARRAYS_FILE, **arrays)
    write_json(directory / INFO_FILE, info)
