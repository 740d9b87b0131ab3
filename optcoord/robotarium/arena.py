"""The Robotarium testbed as the generator sees it: its arena, its robots, and the map that
places a design in the arena.

The numbers are those of the Robotarium's own simulator (``rps.robotarium_abc``, which the
testbed runs the same script against): GRITSbot unicycles of diameter 0.11 m, wheel radius
0.016 m and wheel base 0.105 m, at most 0.2 m/s forward, wheel speeds at most 0.2/0.016 =
12.5 rad/s; a rectangular arena [-1.6, 1.6] x [-1, 1] m; one control step every 0.033 s; at
most 50 robots.  The simulator counts an iteration "over the actuator limits" when a wheel
speed exceeds 12.5 rad/s, a collision when two centres are at most a diameter apart.

A robot driven through its off-centre point at distance b (rps's single-integrator mapping,
the same point as report (56)) turns the point's velocity u into ``v = e(th) . u`` and
``w = e(th)^perp . u / b``; its wheels turn at ``(v -+ (L/2) w) / r``, so the wheel limit is
``|v| + (L/2)|w| <= 0.2``, and the largest point speed every heading allows is
``0.2 / sqrt(1 + (L / 2b)^2)`` (:func:`point_speed_limit`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "ARENA",
    "BASE_LENGTH",
    "MARGIN",
    "MAX_ROBOTS",
    "MAX_SPEED",
    "MAX_WHEEL_SPEED",
    "ROBOT_DIAMETER",
    "TIME_STEP",
    "WHEEL_RADIUS",
    "Placement",
    "fit",
    "point_speed_limit",
    "safety_radius",
]

FloatArray = NDArray[np.float64]

ARENA = (-1.6, 1.6, -1.0, 1.0)
"""x_min, x_max, y_min, y_max of the arena (m)."""
TIME_STEP = 0.033
"""Seconds per control step."""
ROBOT_DIAMETER = 0.11
WHEEL_RADIUS = 0.016
BASE_LENGTH = 0.105
MAX_SPEED = 0.2
"""Forward speed limit (m/s)."""
MAX_WHEEL_SPEED = MAX_SPEED / WHEEL_RADIUS
"""Wheel speed limit (rad/s), 12.5."""
MAX_ROBOTS = 50

MARGIN = 0.15
"""Metres kept free between the design's extent and the arena's walls."""


def point_speed_limit(offset: float) -> float:
    """The largest speed of the off-centre point at distance ``offset`` that keeps both wheels
    within their limit whatever the heading (module docstring)."""
    return MAX_SPEED / math.sqrt(1.0 + (BASE_LENGTH / (2.0 * offset)) ** 2)


def safety_radius(offset: float) -> float:
    """The distance the barrier keeps between off-centre points so that the robots' centres
    (at most ``2 offset`` closer) stay more than a diameter apart, with 2 cm to spare; at
    least the 0.12 m rps accepts."""
    return max(0.12, ROBOT_DIAMETER + 2.0 * offset + 0.02)


@dataclass(frozen=True)
class Placement:
    """The similarity ``q -> scale * q + shift`` from the design's plane to the arena's."""

    scale: float
    shift: FloatArray

    def point(self, q: ArrayLike) -> FloatArray:
        return np.asarray(self.scale * np.asarray(q, dtype=np.float64) + self.shift)

    def poses(self, poses: ArrayLike) -> FloatArray:
        """(N, 3) poses: positions mapped, headings kept."""
        q = np.array(poses, dtype=np.float64)
        q[:, :2] = self.point(q[:, :2])
        return q


def fit(points: ArrayLike) -> Placement:
    """Place the extent of ``points`` (P, 2), everything the design visits, in the middle of
    the arena within :data:`MARGIN` of its walls; a design that fits already keeps its size
    (scale <= 1: a design in metres stays in metres)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    lo, hi = p.min(axis=0), p.max(axis=0)
    room = np.array([ARENA[1] - ARENA[0], ARENA[3] - ARENA[2]]) - 2 * MARGIN
    extent = np.maximum(hi - lo, 1e-12)
    scale = float(min(1.0, *(room / extent)))
    centre = np.array([(ARENA[0] + ARENA[1]) / 2, (ARENA[2] + ARENA[3]) / 2])
    return Placement(scale, centre - scale * (lo + hi) / 2)
