"""Validation of the plain data the checkers take, written here and not borrowed from optcoord.

The checkers accept numbers (NumPy arrays, nested lists, scipy.sparse matrices), never an
optcoord object; what they cannot use raises :class:`InvalidInput`, a :class:`ValueError`
naming the argument and what was expected.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = [
    "InvalidInput",
    "delay_on_links",
    "instant_matrices",
    "sensing_matrices",
    "sensing_matrix",
]


class InvalidInput(ValueError):
    """A checker was given data it cannot check (wrong shape, not 0/1, NaN, ...)."""


def sensing_matrix(matrix: Any, name: str = "S") -> sp.csr_array:
    """One sensing/communication matrix S as a canonical int8 CSR array.

    S must be square and non-empty, hold only zeros and ones, and have ``S[i][i] = 1``.

    Examples
    --------
    >>> sensing_matrix([[1, 0], [1, 1]]).nnz
    3
    >>> sensing_matrix([[1, 2], [0, 1]])
    Traceback (most recent call last):
    ...
    verify.inputs.InvalidInput: S: entries must be 0 or 1, found 2
    """
    if sp.issparse(matrix):
        csr = sp.csr_array(matrix, dtype=np.float64)
        values = csr.data
    else:
        try:
            dense = np.asarray(matrix, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidInput(f"{name}: expected a matrix of numbers ({exc})") from exc
        if dense.ndim != 2:
            raise InvalidInput(f"{name}: expected a square 2-D matrix, got shape {dense.shape}")
        csr = sp.csr_array(dense)
        values = dense.ravel()
    rows, cols = csr.shape
    if rows != cols or rows == 0:
        raise InvalidInput(f"{name}: expected a non-empty square matrix, got shape {csr.shape}")
    if not np.isfinite(values).all():
        raise InvalidInput(f"{name}: entries must be 0 or 1, found NaN or infinity")
    odd = values[(values != 0) & (values != 1)]
    if odd.size:
        raise InvalidInput(f"{name}: entries must be 0 or 1, found {odd[0]:g}")
    diagonal = csr.diagonal()
    if (diagonal != 1).any():
        i = int(np.flatnonzero(diagonal != 1)[0])
        raise InvalidInput(f"{name}: S[{i}][{i}] must be 1, got {diagonal[i]:g}")
    out = sp.csr_array(csr, dtype=np.int8)
    out.eliminate_zeros()
    out.sum_duplicates()
    out.sort_indices()
    return out


def sensing_matrices(matrices: Any) -> list[sp.csr_array]:
    """A sequence of K matrices of one size: a (K, N, N) array, a list, or one matrix."""
    if sp.issparse(matrices) or (isinstance(matrices, np.ndarray) and matrices.ndim == 2):
        matrices = [matrices]
    try:
        items = list(matrices)
    except TypeError as exc:
        raise InvalidInput("matrices: expected a sequence of (N, N) matrices") from exc
    if not items:
        raise InvalidInput("matrices: expected at least one matrix")
    out = [sensing_matrix(m, name=f"S[{k}]") for k, m in enumerate(items)]
    first = out[0].shape[0]
    for k, m in enumerate(out):
        if m.shape[0] != first:
            raise InvalidInput(
                f"S[{k}]: every matrix of a sequence must have the same size; S[0] is "
                f"{first} x {first}, S[{k}] is {m.shape[0]} x {m.shape[0]}"
            )
    return out


def instant_matrices(value: Any, count: int, n: int, name: str) -> list[sp.csr_array]:
    """``count`` real (N, N) matrices, one per switching instant, as float64 CSR arrays with
    their explicit entries (zeros included) in canonical order.

    ``value`` is a (K, N, N) array (or nested lists) or a sequence of K matrices, each dense or
    scipy.sparse: the gains ``alpha`` and the matrices ``S(t_k)`` of a large network are given
    sparse, and nothing here builds a K x N x N array from them.

    Examples
    --------
    >>> [m.nnz for m in instant_matrices(np.eye(2)[None], 1, 2, "alpha")]
    [2]
    >>> instant_matrices(np.zeros((1, 2, 3)), 1, 2, "alpha")
    Traceback (most recent call last):
    ...
    verify.inputs.InvalidInput: alpha: expected (1, 2, 2), got shape (1, 2, 3)
    """
    if isinstance(value, (np.ndarray, str, bytes)) or not isinstance(value, Sequence):
        arr = _real(value, name)
        if arr.shape != (count, n, n):
            raise InvalidInput(f"{name}: expected ({count}, {n}, {n}), got shape {arr.shape}")
        return [sp.csr_array(m) for m in arr]
    if len(value) != count:
        raise InvalidInput(f"{name}: expected {count} matrices (one per instant), got {len(value)}")
    out = []
    done: dict[int, sp.csr_array] = {}  # a network's few matrices, listed instant by instant
    for k, item in enumerate(value):
        if id(item) in done:
            out.append(done[id(item)])
            continue
        csr = sp.csr_array(item, dtype=np.float64) if sp.issparse(item) else None
        if csr is None:
            csr = sp.csr_array(_real(item, f"{name}[{k}]"))
        if csr.shape != (n, n):
            raise InvalidInput(f"{name}[{k}]: expected ({n}, {n}), got shape {csr.shape}")
        csr.sum_duplicates()
        csr.sort_indices()
        if not np.isfinite(csr.data).all():
            raise InvalidInput(f"{name}[{k}]: expected finite numbers")
        done[id(item)] = csr
        out.append(csr)
    return out


def delay_on_links(delay: Any, rows: Any, cols: Any, n: int) -> NDArray[np.float64]:
    """``tau_lj`` on the links ``(rows[e], cols[e])`` from one number or an (N, N) matrix;
    an agent reads itself undelayed (0 on the diagonal).

    Examples
    --------
    >>> delay_on_links(0.5, np.array([0, 1]), np.array([1, 1]), 2).tolist()
    [0.5, 0.0]
    """
    tau = _real(delay, "delay")
    if tau.ndim == 0:
        values = np.full(np.shape(rows), float(tau))
    elif tau.shape == (n, n):
        values = tau[rows, cols].astype(np.float64)
    else:
        raise InvalidInput(f"delay: expected one number or ({n}, {n}), got shape {tau.shape}")
    return np.where(np.asarray(rows) == np.asarray(cols), 0.0, values)


def _real(value: Any, name: str) -> NDArray[np.float64]:
    """An array of finite real numbers, or :class:`InvalidInput` naming ``name``."""
    try:
        arr = np.asarray(value)
    except ValueError as exc:  # ragged nested lists
        raise InvalidInput(f"{name}: expected an array of numbers ({exc})") from exc
    if np.iscomplexobj(arr) or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise InvalidInput(f"{name}: expected real numbers, got dtype {arr.dtype}")
    arr = arr.astype(np.float64)
    if not np.isfinite(arr).all():
        raise InvalidInput(f"{name}: expected finite numbers")
    return arr
