"""Random switching networks for campaigns: one problem per (campaign, seed), a pure function.

Families (``[generator] family``), each drawing ``matrices`` sensing matrices S(t_k) of one
period (``S[i][j] = 1``: agent i receives from j; the diagonal is 1):

* ``erdos_renyi``: every off-diagonal entry 1 with probability ``p``, independently;
* ``k_out``: every agent sends to ``k = p`` others chosen uniformly;
* ``ring_chords``: the directed ring (i receives from i - 1) spread over the period (ring link
  i in matrix i mod K), plus chords with probability ``p`` in every matrix;
* ``geometric``: robots at uniform positions in the unit square (redrawn per matrix), linked
  both ways within the range ``p``.

Dwell times are uniform in ``dwell`` (one per matrix), the delay bound uniform in ``delay`` (one
value for every link), initial scalar states uniform in ``initial``.  With ``complete`` the
draw is repeated (up to 1,000 times) until the periodic sequence is sequentially complete
(:func:`verify.completeness.check_sequence`).  The random stream is seeded by the campaign's
digest and the seed, so a task is reproduced alone from them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from optcoord.campaign.spec import Campaign
from optcoord.errors import SpecError
from verify.completeness import check_sequence

__all__ = ["draw_problem", "task_rng"]

_ATTEMPTS = 1000


def task_rng(campaign: Campaign, seed: int) -> np.random.Generator:
    """The random stream of one seed: seeded by the campaign's digest and the seed."""
    return np.random.default_rng([int(campaign.digest[:16], 16), int(seed)])


def _matrix(family: str, agents: int, p: float, k: int, count: int, rng: Any) -> np.ndarray:
    s = np.eye(agents, dtype=np.int64)
    if family == "erdos_renyi":
        s |= (rng.random((agents, agents)) < p).astype(np.int64)
    elif family == "k_out":
        for j in range(agents):
            others = [i for i in range(agents) if i != j]
            for i in rng.choice(others, size=int(p), replace=False):
                s[i, j] = 1
    elif family == "ring_chords":
        for i in range(agents):
            if i % count == k:
                s[i, (i - 1) % agents] = 1
        s |= (rng.random((agents, agents)) < p).astype(np.int64)
    else:  # geometric
        pos = rng.random((agents, 2))
        d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
        s |= (d <= p).astype(np.int64)
    np.fill_diagonal(s, 1)
    return s


def draw_problem(campaign: Campaign, seed: int) -> tuple[dict[str, Any], dict[str, float]]:
    """The problem file contents of one seed, and the drawn values a summary groups by
    (``dwell_max``, ``delay``).

    Raises
    ------
    SpecError
        When ``complete`` is asked for and 1,000 draws never gave a complete sequence.
    """
    rng = task_rng(campaign, seed)
    if campaign.problem is not None:
        problem = dict(campaign.problem)
        if campaign.initial is not None and "agents" in problem:
            problem["agents"] = _redrawn(problem["agents"], campaign.initial, rng)
        for kind in ("formation", "coverage"):
            if campaign.initial is not None and kind in problem:
                table = dict(problem[kind])
                table["initial"] = _poses(len(table["initial"]), campaign.initial, rng)
                problem[kind] = table
        return problem, {"dwell_max": float("nan"), "delay": float("nan")}
    g = campaign.generator or {}
    n, count = int(g["agents"]), int(g["matrices"])
    for _ in range(_ATTEMPTS):
        mats = [_matrix(g["family"], n, g["p"], k, count, rng) for k in range(count)]
        if (
            not g["complete"]
            or check_sequence([sp.csr_array(m) for m in mats], window=count, periodic=True).holds
        ):
            break
    else:
        raise SpecError(
            campaign.source,
            "generator.complete",
            f"no complete sequence in {_ATTEMPTS} draws of seed {seed}: raise p",
        )
    dwell = rng.uniform(g["dwell"][0], g["dwell"][1], count)
    delay = float(rng.uniform(g["delay"][0], g["delay"][1]))
    initial = rng.uniform(g["initial"][0], g["initial"][1], n)
    problem = {
        "network": {
            "matrices": [m.tolist() for m in mats],
            "dwell": [float(d) for d in dwell],
            "periodic": True,
            "delay": delay,
        },
        "agents": [
            {"preset": "single_integrator", "count": n, "initial": [[float(v)] for v in initial]}
        ],
        "gains": {"horizon": float(g["horizon"])},
        "cost": {"Q": 1.0, "R": 1.0},
    }
    return problem, {"dwell_max": float(dwell.max()), "delay": delay}


def _poses(count: int, bounds: tuple[float, float], rng: np.random.Generator) -> list[list[float]]:
    """Robot poses: x and y uniform in ``bounds``, the heading uniform in [-pi, pi)."""
    xy = rng.uniform(bounds[0], bounds[1], (count, 2))
    heading = rng.uniform(-np.pi, np.pi, count)
    return [[float(a), float(b), float(h)] for (a, b), h in zip(xy, heading, strict=True)]


def _redrawn(
    tables: list[dict[str, Any]], bounds: tuple[float, float], rng: np.random.Generator
) -> list[dict[str, Any]]:
    """The base problem's agent tables, each with scalar initial states drawn uniformly."""
    out = []
    for table in tables:
        count = int(table.get("count", 1))
        draws = [float(v) for v in rng.uniform(bounds[0], bounds[1], count)]
        initial: Any = [[v] for v in draws] if "count" in table else [draws[0]]
        out.append({**table, "initial": initial})
    return out
