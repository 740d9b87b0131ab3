"""Problems shared by the tests (and the benchmarks), so that none is pasted twice: the
sequences (5) and (7) of the report's Example 1, read from the files optcoord ships, and the
random-network campaigns of ``benchmarks/verdict_campaign.py``, random switching sequences
and the obviously-correct search for complete windows."""

import tomllib
from typing import Any

import numpy as np

from optcoord.io.examples import example_path


def network_matrices(example: str) -> list[list[list[int]]]:
    """The ``network.matrices`` of a shipped example, as nested lists."""
    return tomllib.loads(example_path(example).read_text())["network"]["matrices"]


SEQUENCE_5 = network_matrices("report_sequence_5.toml")
"""The report's sequence (5): three agents, a period of three matrices."""

SEQUENCE_7 = network_matrices("report_sequence_7.toml")
"""The report's sequence (7)."""


FAMILIES = {"erdos_renyi": 0.3, "k_out": 2, "ring_chords": 0.15, "geometric": 0.5}
"""The generator families of the verdict campaigns, with their parameter ``p``."""


def verdict_campaign(family: str, theorem: int, seeds: int, agents: int) -> Any:
    """One campaign of ``benchmarks/verdict_campaign.py``: ``seeds`` random networks of a family,
    3 matrices, dwell 0.1-0.3 s, no delays under Theorem 1 and 0.02-0.08 s under Theorem 2, the
    ``report`` objective to 20 s (its draws are a function of all of these)."""
    from optcoord.campaign.spec import campaign_from_dict

    delay = [0.0, 0.0] if theorem == 1 else [0.02, 0.08]
    return campaign_from_dict(
        {
            "campaign": {"seeds": seeds, "name": f"{family}-thm{theorem}-n{agents}"},
            "generator": {
                "family": family,
                "agents": agents,
                "p": FAMILIES[family],
                "matrices": 3,
                "dwell": [0.1, 0.3],
                "delay": delay,
                "horizon": 20.0,
            },
            "methods": [{"job": "synth_gains", "theorem": theorem, "objective": "report"}],
        },
        source=f"verdict-benchmark-{family}-{theorem}.toml",
    )


def random_sequence(
    rng: np.random.Generator, n: int, k: int, density: float, dtype: Any = np.int64
) -> list[np.ndarray]:
    """``k`` random 0/1 matrices of ``n`` agents, each off-diagonal entry 1 with probability
    ``density``, the diagonal 1."""
    mats = []
    for _ in range(k):
        m = (rng.random((n, n)) < density).astype(dtype)
        np.fill_diagonal(m, 1)
        mats.append(m)
    return mats


def first_complete_windows(mats: list[np.ndarray]) -> list[tuple[int, int]]:
    """The obviously-correct window search: for each k, the first end whose union of
    k..end-1 is complete (checked anew), with end an instant of the run (end <= K - 1)."""
    from verify.completeness import check_sequence

    out = []
    for k in range(len(mats)):
        for end in range(k + 1, len(mats)):
            if check_sequence(mats[k:end], witness=False).holds:
                out.append((k, end))
                break
    return out


def converse_agent() -> Any:
    """The converse-HJB agent (Nevistic-Primbs): with Q = I, R = 1 and the leader at the origin,
    V* = x1^2/2 + x2^2 and u* = -(cos(2 x1) + 2) x2."""
    from optcoord.model.agents import AgentModel

    return AgentModel.from_strings(
        ["x1", "x2"],
        ["u"],
        ["-x1 + x2", "-0.5*x1 - 0.5*x2*(1 - (cos(2*x1) + 2)**2)"],
        [["0"], ["cos(2*x1) + 2"]],
    )
