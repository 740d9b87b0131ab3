"""Figures, drawn with matplotlib's object API (no global pyplot state, no display needed)."""

from __future__ import annotations

import base64
import io
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch
from numpy.typing import ArrayLike

from optcoord.model.network import Topology

__all__ = [
    "LABELLED_LINES",
    "MAX_DRAWN_AGENTS",
    "draw_information_graph",
    "figure_png",
    "plot_weights",
    "png_data_uri",
]

LABELLED_LINES = 12
"""A weights plot with at most this many lines labels every one in its legend; with more, it
labels none and says how many lines it draws."""

MAX_DRAWN_AGENTS = 60
"""Graphs with more agents are not drawn (the picture would not be readable)."""


def figure_png(fig: Figure) -> bytes:
    """Render a figure to PNG bytes."""
    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    return buffer.getvalue()


def plot_weights(ax: Any, history: Sequence[Sequence[ArrayLike]]) -> None:
    """Every weight ``theta[i][k]`` over the iterations (``history[l][i]``: agent i's weights
    at iteration l + 1), one line each; the legend names every line when there are at most
    :data:`LABELLED_LINES`, else the axes' title says how many there are."""
    if not history:
        return
    iters = np.arange(1, len(history) + 1)
    sizes = [np.size(w) for w in history[0]]
    labelled = sum(sizes) <= LABELLED_LINES
    for i, size in enumerate(sizes):
        values = np.array([np.ravel(rec[i]) for rec in history])
        for k in range(size):
            label = f"theta[{i}][{k}]" if labelled else None
            ax.plot(iters, values[:, k], marker="o", markersize=3, label=label)
    ax.set_ylabel("weights")
    if labelled:
        ax.legend(fontsize=6, ncol=min(4, max(1, sum(sizes))), loc="best")
    else:
        ax.set_title(f"{sum(sizes)} weights (one line each)", fontsize=8)


def png_data_uri(png: bytes) -> str:
    """A ``data:`` URI embedding PNG bytes in HTML."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def draw_information_graph(
    topology: Topology,
    *,
    blocks: Sequence[ArrayLike] = (),
    tree: ArrayLike = (),
    outline_first: bool = True,
    title: str = "",
) -> Figure:
    """Draw the information graph of S: an arrow j -> i for every ``S[i, j] = 1``.

    Agents sit on a circle, coloured by block of the canonical form; with ``outline_first``
    the first block (the root block, when S is complete) is outlined.  Edges of ``tree``
    (rows ``[sender, receiver, ...]``) are drawn bold.
    """
    n = topology.n_agents
    if n > MAX_DRAWN_AGENTS:
        raise ValueError(f"graphs of more than {MAX_DRAWN_AGENTS} agents are not drawn (N = {n})")
    angles = np.pi / 2 - 2 * np.pi * np.arange(n) / n
    pos = np.column_stack([np.cos(angles), np.sin(angles)])
    colour = np.zeros(n, dtype=int)
    for b, members in enumerate(blocks):
        colour[np.asarray(members, dtype=np.intp)] = b
    fig = Figure(figsize=(3.2, 3.2))
    ax = fig.add_subplot()
    bold = {(int(r[0]), int(r[1])) for r in np.asarray(tree, dtype=np.intp).reshape(-1, 3)}
    for receiver, sender in topology.edges():
        in_tree = (int(sender), int(receiver)) in bold
        ax.add_patch(
            FancyArrowPatch(
                pos[sender],
                pos[receiver],
                arrowstyle="-|>",
                mutation_scale=14,
                shrinkA=13,
                shrinkB=13,
                connectionstyle="arc3,rad=0.12",
                linewidth=2.4 if in_tree else 1.0,
                color="black" if in_tree else "0.55",
            )
        )
    palette = ["#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860", "#da8bc3"]
    for i in range(n):
        root = outline_first and len(blocks) > 0 and i in np.asarray(blocks[0])
        ax.scatter(
            pos[i, 0],
            pos[i, 1],
            s=420,
            color=palette[colour[i] % len(palette)],
            zorder=3,
            edgecolors="black" if root else "white",
            linewidths=2.5 if root else 1.0,
        )
        ax.text(
            pos[i, 0],
            pos[i, 1],
            str(i),
            ha="center",
            va="center",
            color="white",
            zorder=4,
            fontsize=10,
            fontweight="bold",
        )
    ax.set_xlim(-1.35, 1.35)
    ax.set_ylim(-1.35, 1.35)
    ax.set_aspect("equal")
    ax.axis("off")
    if title:
        ax.set_title(title, fontsize=9)
    return fig
