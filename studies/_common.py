"""Helpers shared by the studies: figures and the summary, written whole or not at all."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from optcoord.consensus.trajectory import Trajectory
from optcoord.io.figures import figure_png
from optcoord.io.staged_output import staged_directory, write_json

__all__ = ["Claim", "consensus_time", "save_study", "spread_figure", "write_study"]


@dataclass(frozen=True)
class Claim:
    """What the report states, whether this study expects to reproduce it, what it measured.

    ``expected`` is False only for a statement the study declares it cannot reproduce, with
    ``why`` (a documented defect of the text or a reading in the docs).  The claim *agrees*
    when the measurement matches the declaration; ``optcoord study`` exits 1 otherwise.
    ``note`` explains a measured figure that reads like a failure but is not one.
    """

    statement: str
    source: str
    reproduced: bool
    measured: str
    expected: bool = True
    why: str = ""
    note: str = ""

    @property
    def agrees(self) -> bool:
        return self.reproduced == self.expected

    def to_dict(self) -> dict[str, Any]:
        return {
            "statement": self.statement,
            "source": self.source,
            "expected": self.expected,
            "reproduced": self.reproduced,
            "agrees": self.agrees,
            "measured": self.measured,
            "why": self.why,
            "note": self.note,
        }


def consensus_time(traj: Trajectory, *, fraction: float = 0.01) -> float | None:
    """First time after which the spread (max over coordinates) stays below ``fraction`` of
    its initial value; None if it never does."""
    spread = traj.spread.max(axis=1)
    above = np.flatnonzero(spread > fraction * spread[0])
    if above.size == 0:
        return float(traj.t[0])
    last = int(above[-1])
    if last == spread.size - 1:
        return None
    # the spread is piecewise linear: interpolate the crossing on the last segment above
    t0, t1, s0, s1 = traj.t[last], traj.t[last + 1], spread[last], spread[last + 1]
    level = fraction * spread[0]
    return float(t0 + (s0 - level) * (t1 - t0) / (s0 - s1)) if s0 != s1 else float(t1)


def spread_figure(
    runs: Mapping[str, Trajectory], *, title: str, coordinate_names: tuple[str, ...] = ()
) -> Figure:
    """One panel of states per run and a shared panel of spreads (log scale)."""
    fig = Figure(figsize=(7.5, 2.4 * (len(runs) + 1)))
    axes = fig.subplots(len(runs) + 1, 1, sharex=True, squeeze=False)[:, 0]
    for ax, (name, traj) in zip(axes, runs.items(), strict=False):
        for a in range(traj.x.shape[1]):
            for d in range(traj.x.shape[2]):
                label = f"x{a}" + (f".{coordinate_names[d]}" if coordinate_names else "")
                ax.plot(traj.t, traj.x[:, a, d], linewidth=1.1, label=label)
        ax.set_title(name, fontsize=9)
        ax.set_ylabel("state")
        if traj.x.shape[1] * traj.x.shape[2] <= 8:
            ax.legend(fontsize=6, ncol=4)
    for name, traj in runs.items():
        axes[-1].semilogy(traj.t, np.maximum(traj.spread.max(axis=1), 1e-16), label=name)
    axes[-1].set_ylabel("spread")
    axes[-1].set_xlabel("t (s)")
    axes[-1].legend(fontsize=7)
    axes[0].figure.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def save_study(
    out_dir: str | Path,
    figures: Mapping[str, Figure],
    summary: dict[str, Any],
    claims: Sequence[Claim],
) -> Path:
    """Add the claims to ``summary`` and write ``<name>.png`` for each figure and
    ``summary.json``; returns the directory."""
    with staged_directory(out_dir) as stage:
        write_study(stage, figures, summary, claims)
    return Path(out_dir)


def write_study(
    directory: Path, figures: Mapping[str, Figure], summary: dict[str, Any], claims: Sequence[Claim]
) -> None:
    """What :func:`save_study` writes, into a directory already staged (a study that writes
    more than its figures and summary stages its whole directory itself)."""
    if not claims:
        raise ValueError("a study declares at least one claim of the report")
    summary["claims"] = [c.to_dict() for c in claims]
    for name, fig in figures.items():
        (directory / f"{name}.png").write_bytes(figure_png(fig))
    write_json(directory / "summary.json", summary)
