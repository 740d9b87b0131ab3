"""The problems of the applications: a formation of unicycles and a coverage deployment, as the
``[formation]`` and ``[coverage]`` problem files describe them (docs/problem-files.md).

Plain validated data: the laws that run them are in :mod:`optcoord.apps`, the jobs that run,
check and write them in :mod:`optcoord.jobs`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from optcoord.model.expressions import Expression
from optcoord.model.network import SwitchingSequence

__all__ = [
    "COVERAGE_LAWS",
    "FORMATION_LAWS",
    "NAMED_SHAPES",
    "CoverageProblem",
    "FormationProblem",
    "regular_polygon",
]

FloatArray = NDArray[np.float64]

FORMATION_LAWS = ("sign", "chained")
"""``sign``: the linearised sign law (57)-(58) with Theorem 1 gains; ``chained``: the chained
form with distributed observers (Theorem 5)."""

COVERAGE_LAWS = ("gradient", "chained")
"""``gradient``: the sampled gradient law (77) on the off-centre points; ``chained``: the
consensus-based centroid control in chained form."""

NAMED_SHAPES = {
    "triangle": 3,
    "square": 4,
    "pentagon": 5,
    "hexagon": 6,
    "heptagon": 7,
    "octagon": 8,
}
"""Regular polygons by name (their number of vertices); ``polygon`` is the regular polygon with
one vertex per robot."""


def regular_polygon(vertices: int, size: float) -> FloatArray:
    """Offsets (V, 2) of a regular polygon of circumradius ``size`` centred at 0, the first
    vertex on the frame's first axis, counter-clockwise."""
    angles = 2 * np.pi * np.arange(vertices) / vertices
    return np.asarray(size * np.column_stack([np.cos(angles), np.sin(angles)]))


@dataclass(frozen=True)
class FormationProblem:
    """A ``[formation]`` file.

    Attributes
    ----------
    network : SwitchingSequence
        The sensing matrices S(t_k), as in every ``[network]``.
    law : str
        One of :data:`FORMATION_LAWS`.
    offsets : (N, 2) ndarray
        The shape: robot i's offset a_i = (a_i1, a_i2) in the frame of the desired trajectory
        (report (54)).
    shape : str
        The shape's name (a key of :data:`NAMED_SHAPES`, ``polygon``) or ``offsets``.
    initial : (N, 3) ndarray
        Start poses (x, y, theta).
    start, velocity : (2,) ndarray
        The desired trajectory q_0(t) = start + velocity t.
    heading : float
        The frame's direction (radians) when ``velocity`` is zero; else the velocity's.
    horizon : float
        Seconds simulated.
    radius : float
        Off-centre distance R of (56) (sign law).
    gains : mapping
        The ``[gains]`` table (sign law: Theorem 1 settings).
    informed : tuple of int
        Robots that see the leader (chained law).
    sample_time, a2, observer_margin : float
        The chained law's sampling period, input amplitude a2 and observer margin.
    """

    network: SwitchingSequence
    law: str
    offsets: FloatArray
    shape: str
    initial: FloatArray
    start: FloatArray
    velocity: FloatArray
    heading: float
    horizon: float
    radius: float = 0.1
    gains: Mapping[str, Any] = field(default_factory=dict)
    informed: tuple[int, ...] = (0,)
    sample_time: float = 0.1
    a2: float = 0.2
    observer_margin: float = 0.5
    source: str = "<formation>"

    @property
    def n_agents(self) -> int:
        return int(self.offsets.shape[0])

    @property
    def frame_heading(self) -> float:
        """The direction of the frame's first axis."""
        if np.any(self.velocity != 0):
            return float(np.arctan2(self.velocity[1], self.velocity[0]))
        return self.heading


@dataclass(frozen=True)
class CoverageProblem:
    """A ``[coverage]`` file.

    Attributes
    ----------
    region : (V, 2) ndarray
        The region Q, a simple polygon (convex or not), counter-clockwise.
    initial : (N, 3) ndarray
        Start poses (x, y, theta).
    law : str
        One of :data:`COVERAGE_LAWS`.
    density : Expression or None
        phi(x, y); None is the uniform density 1.
    comm_range, sensing_range : float
        The communication and sensing ranges (inf for none).
    gain, sample_time, offset : float
        The gradient law's gain k, sampling period T_s and off-centre distance b.
    max_steps : int
        Sampling steps at most.
    epsilon : float
        Algorithm 1's stopping rule: every centroid moved by at most sqrt(epsilon).
    a2 : float
        The chained law's input amplitude.
    """

    region: FloatArray
    initial: FloatArray
    law: str = "gradient"
    density: Expression | None = None
    comm_range: float = np.inf
    sensing_range: float = np.inf
    gain: float = 1.0
    sample_time: float = 0.1
    offset: float = 0.1
    max_steps: int = 2000
    epsilon: float = 1e-12
    a2: float = 0.5
    source: str = "<coverage>"

    @property
    def n_agents(self) -> int:
        return int(self.initial.shape[0])
