"""Shared test helpers: slow, obviously-correct references written for the tests."""

from __future__ import annotations

import os

import numpy as np
from hypothesis import settings

from optcoord.model.agents import AgentModel
from optcoord.optimal.network_ocp import NetworkOCP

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


# The converse-HJB problem (Nevistic-Primbs): V* = x1^2/2 + x2^2, u* = -(cos(2 x1) + 2) x2
CONVERSE = AgentModel.from_strings(
    ["x1", "x2"],
    ["u"],
    ["-x1 + x2", "-0.5*x1 - 0.5*x2*(1 - (cos(2*x1) + 2)**2)"],
    [["0"], ["cos(2*x1) + 2"]],
)


def converse() -> NetworkOCP:
    """The converse-HJB problem as a single agent pinned to a leader at the origin."""
    return NetworkOCP.build([CONVERSE], [[1]], pinning=[1.0])
