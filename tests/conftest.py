"""Shared test helpers: slow, obviously-correct references written for the tests."""

from __future__ import annotations

import os

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import is_hypothesis_test, settings
from problems import converse_agent

from optcoord.optimal.network_ocp import NetworkOCP

# CI's test run draws the same examples every time (reproducible); local runs explore new ones.
# OPTCOORD_HYPOTHESIS=random draws new examples whatever the machine: .ci/run's second pass over
# the property tests, with a daily seed printed in the log (docs/testing.md).
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("random", derandomize=False, print_blob=True)
if os.environ.get("OPTCOORD_HYPOTHESIS") == "random":
    settings.load_profile("random")
elif os.environ.get("CI"):
    settings.load_profile("ci")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark ``property`` the hypothesis tests whose examples are drawn (not those that fix
    their own examples with ``derandomize=True``, such as the input fuzz)."""
    for item in items:
        function = getattr(item, "obj", None)
        if not is_hypothesis_test(function):
            continue
        own = getattr(function, "_hypothesis_internal_use_settings", None)
        if own is None or not own.derandomize or settings.default.derandomize:
            item.add_marker(pytest.mark.property)


@pytest.fixture(scope="session")
def quick_demo(tmp_path_factory):
    """``optcoord demo --quick`` run once for the session: its page, and every study's output
    (tests/test_studies.py reads them; tests/test_demo_page.py opens the page in chromium)."""
    from optcoord.cli import main

    out = tmp_path_factory.mktemp("demo") / "demo"
    assert main(["demo", "--quick", "--quiet", "--out", str(out)]) == 0
    return out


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


def converse() -> NetworkOCP:
    """The converse-HJB problem as a single agent pinned to a leader at the origin."""
    return NetworkOCP.build([CONVERSE], [[1]], pinning=[1.0])


CONVERSE = converse_agent()
"""The converse-HJB agent (:func:`problems.converse_agent`)."""


def lyapunov_nash(a, bs, ms, rs, k0, iterations=400):
    """Coupled Riccati equations by simultaneous (Jacobi) policy iteration: every player
    evaluates the joint policy by a Lyapunov equation (scipy) and then improves."""
    ks = [np.array(k, dtype=float) for k in k0]
    for _ in range(iterations):
        a_cl = a - sum(b @ k for b, k in zip(bs, ks, strict=True))
        assert np.linalg.eigvals(a_cl).real.max() < 0
        ps = []
        for i in range(len(bs)):
            w = ms[i] + sum(ks[j].T @ rs[i][j] @ ks[j] for j in range(len(bs)))
            ps.append(sla.solve_continuous_lyapunov(a_cl.T, -w))
        new = [np.linalg.solve(rs[i][i], bs[i].T @ ps[i]) for i in range(len(bs))]
        if max(np.abs(n - k).max() for n, k in zip(new, ks, strict=True)) < 1e-14:
            return new, ps
        ks = new
    raise AssertionError("the reference did not converge")


def cli_record(problem, record, *flags):
    """``optcoord record PROBLEM --out RECORD FLAGS...``: the exit status."""
    from optcoord.cli import main

    return main(["record", str(problem), "--out", str(record), *flags])


def cli_learn(problem, record, out, *flags):
    """``optcoord pi PROBLEM --data RECORD --out OUT FLAGS...``: the exit status."""
    from optcoord.cli import main

    return main(["pi", str(problem), "--data", str(record), "--out", str(out), *flags])
