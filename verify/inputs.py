"""Validation of the plain data the checkers take, written here and not borrowed from optcoord.

The checkers accept numbers (NumPy arrays, nested lists, scipy.sparse matrices), never an
optcoord object; what they cannot use raises :class:`InvalidInput`, a :class:`ValueError`
naming the argument and what was expected.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

__all__ = ["InvalidInput", "sensing_matrices", "sensing_matrix"]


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
