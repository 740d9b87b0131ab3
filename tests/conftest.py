"""Shared test helpers: slow, obviously-correct references written for the tests."""

from __future__ import annotations

import os

import numpy as np
from hypothesis import settings

# CI runs the same examples every time (reproducible); local runs explore new ones.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


def reach_closure(s: np.ndarray) -> np.ndarray:
    """reach[a, b] is True when information flows from agent a to agent b (a path a -> ... -> b).

    Brute force: Warshall's algorithm on the information graph (edge j -> i when S[i, j] = 1).
    """
    n = s.shape[0]
    reach = (np.asarray(s).T != 0) | np.eye(n, dtype=bool)
    for k in range(n):
        reach |= reach[:, [k]] & reach[[k], :]
    return reach


def has_spanning_tree(s: np.ndarray) -> bool:
    """Some agent reaches every agent (brute force)."""
    return bool(reach_closure(s).all(axis=1).any())
