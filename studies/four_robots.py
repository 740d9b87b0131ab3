"""Experimental-validation paper, Sec. IV-A: four agents under the switching sequence (18).

Sign control (13) against the linear control (10), time to consensus measured.  The paper
uses the gain (14) (= report (11)) for its directed topology and quotes 3.6 s with the sign
function and 4.7 s without it, for its own initial positions, which are not given: this study
uses generic positions (stated in the summary), and adds Theorem 1 gains.  From the corners
of a square, sign control with equal gains does not move at all (recorded in the summary).  The
update time t_s = 0.05 s is the dwell; the fourth matrix of (18), printed "s2" again, is s4.
Positions are the 2-D off-centre points of the robots (experimental-validation paper (10)),
each coordinate with its own sign.

    python -m studies four_robots --out out/four_robots [--quick]
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from optcoord.consensus.gains import GainSettings, GainSynthesizer
from optcoord.consensus.simulation import (
    simulate_event_driven,
    simulate_linear_consensus,
)
from optcoord.consensus.trajectory import Trajectory
from optcoord.model.network import SwitchingSequence
from studies._common import Claim, consensus_time, save_study, spread_figure
from verify.completeness import check_sequence
from verify.lyapunov import check_extremes_monotone

SEQUENCE_18 = [
    [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [1, 0, 1, 1]],
    [[1, 1, 0, 1], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
    [[1, 0, 0, 0], [1, 1, 1, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
    [[1, 0, 0, 0], [0, 1, 0, 0], [0, 1, 1, 1], [0, 0, 0, 1]],
]
X0 = ((0.0, 0.0), (2.1, 0.3), (1.7, 2.2), (-0.2, 1.6))
SQUARE = ((0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0))
DWELL = 0.05


def _per_coordinate(
    seq: SwitchingSequence, x0: np.ndarray, make: Any, horizon: float
) -> Trajectory:
    """x and y as two scalar consensus problems with their own gains (as the paper's x and y
    domains), merged into one (T, N, 2) trajectory on the union of the breakpoints."""
    parts = [make(seq, x0[:, d], horizon) for d in range(x0.shape[1])]
    times = np.unique(np.concatenate([p.t for p in parts]))
    x = np.concatenate([p.at(times) for p in parts], axis=2)
    return replace(parts[0], t=times, x=x, events=sum(p.events for p in parts))


def _sign(settings: GainSettings) -> Any:
    return lambda seq, x0, h: simulate_event_driven(
        seq, x0, GainSynthesizer(seq, settings=settings), horizon=h
    )


def run(out_dir: str | Path, *, quick: bool = False) -> dict[str, Any]:
    """Sign (gain (14), Theorem 1) and linear control; writes figures and summary.json."""
    seq = SwitchingSequence(SEQUENCE_18, DWELL, periodic=True)
    horizon = 8.0 if quick else 15.0
    standard = GainSettings(objective="standard")
    designs: dict[str, Any] = {
        "sign control, gain (14)": _sign(standard),
        "sign control, Theorem 1 gains (balanced)": _sign(GainSettings()),
        "sign control, Theorem 1 gains (balanced, ties not excluded)": _sign(
            GainSettings(exclude_ties=False)
        ),
        "sign control, Theorem 1 report's choice (12)": _sign(GainSettings(objective="report")),
        "linear control (10), gain (14)": lambda sq, x0, h: simulate_linear_consensus(
            sq, x0, GainSynthesizer(sq, settings=standard), horizon=h
        ),
    }
    summary: dict[str, Any] = {
        "x0": X0,
        "dwell": DWELL,
        "horizon": horizon,
        "sequence_complete": check_sequence(SEQUENCE_18, periodic=True).holds,
        "paper_quotes_s": {"sign": 3.6, "linear": 4.7},
        "consensus_definition": "spread (max over x and y) stays below 1% of its initial value",
        "coordinates": "x and y are separate scalar problems, each with its own gains",
        "runs": {},
    }
    runs = {}
    for name, make in designs.items():
        traj = _per_coordinate(seq, np.asarray(X0), make, horizon)
        runs[name] = traj
        summary["runs"][name] = {
            "consensus_time_s": consensus_time(traj),
            "spread_end": traj.spread[-1],
            "final_state": traj.x[-1],
            "extremes_monotone": check_extremes_monotone(traj.t, traj.x).holds,
        }
    square = _per_coordinate(seq, np.asarray(SQUARE), designs["sign control, gain (14)"], 2.0)
    summary["square_corners"] = {
        "x0": SQUARE,
        "spread_end": square.spread[-1],
        "note": (
            "from the corners of a square every listening agent is tied with one "
            "neighbour and pulled by the other with an equal gain: sign control does not "
            "move (a Filippov equilibrium that is not consensus)"
        ),
    }
    shown = {k: v for k, v in runs.items() if "not excluded" not in k}
    fig = spread_figure(
        shown,
        title="Four agents, sequence (18): sign vs linear control",
        coordinate_names=("x", "y"),
    )
    claims = _claims(summary, horizon)
    save_study(out_dir, {"four_robots": fig}, summary, claims)
    return summary


def _claims(summary: dict[str, Any], horizon: float) -> list[Claim]:
    """What the papers state, and whether this run reproduces it."""
    r = summary["runs"]
    t14, t1 = r["sign control, gain (14)"], r["sign control, Theorem 1 gains (balanced)"]
    linear = r["linear control (10), gain (14)"]
    return [
        Claim(
            "the switching sequence (18) is sequentially complete",
            "experimental-validation paper, (18)-(19)",
            summary["sequence_complete"],
            f"check_sequence: {summary['sequence_complete']}",
        ),
        Claim(
            "sign control with gain (14) reaches consensus (3.6 s in the paper)",
            "experimental-validation paper, Sec. IV",
            t14["consensus_time_s"] is not None,
            f"1% consensus {_when(t14['consensus_time_s'], horizon)}; spread at the end "
            f"{np.round(t14['spread_end'], 3).tolist()}",
            expected=False,
            why="a neighbour tied with the agent at t_k resists as soon as it moves, so with "
            "equal gains the agent sticks: a Filippov equilibrium that is not consensus, not "
            "covered by the proof's (21) (docs/sign-consensus.md); Theorem 1 gains with tied "
            "links at zero gain remove it",
        ),
        Claim(
            "sign control reaches consensus faster than linear control (3.6 s against 4.7 s)",
            "experimental-validation paper, Sec. IV",
            t1["consensus_time_s"] is not None
            and (
                linear["consensus_time_s"] is None
                or t1["consensus_time_s"] < linear["consensus_time_s"]
            ),
            f"1% consensus: sign control with Theorem 1 gains "
            f"{_when(t1['consensus_time_s'], horizon)}, linear control "
            f"{_when(linear['consensus_time_s'], horizon)}",
            note=_stalled_note(r, horizon),
        ),
    ]


def _when(seconds: float | None, horizon: float) -> str:
    """A consensus time as the page prints it."""
    return f"not reached within {horizon:g} s" if seconds is None else f"at {seconds:.3g} s"


def _stalled_note(runs: dict[str, Any], horizon: float) -> str:
    """The sentence for the figure's panels that stall (they read like a failure)."""
    stalled = [
        f"{name} (spread at the end {np.round(run['spread_end'], 3).tolist()})"
        for name, run in runs.items()
        if run["consensus_time_s"] is None and "linear" not in name and "not excluded" not in name
    ]
    if not stalled:
        return ""
    return (
        f"the figure's panels {'; '.join(stalled)} stall within {horizon:g} s: these gains are "
        "equal on a neighbour tied with the agent at t_k (the report's choice (12) is a closed "
        "form that keeps them), so the agent sticks at a Filippov equilibrium that is not "
        "consensus (see the declared difference above); the balanced Theorem 1 gains give "
        "tied links zero gain and reach consensus"
    )
