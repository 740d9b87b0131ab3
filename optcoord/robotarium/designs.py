"""A verified design placed in the Robotarium's arena: the numbers its ``main.py`` carries, and
optcoord's own simulation of the design, placed, to compare the robots with.

Placing (:func:`optcoord.robotarium.arena.fit`): the similarity q -> s q + shift that puts
everything the design visits (optcoord's simulation of it) inside the arena, with s <= 1.
Lengths scale by s and times stay, so speeds scale by s: the formation's offsets, off-centre
distance, desired velocity, ``u_max`` and ``equal_gain``; the coverage region, ranges and
off-centre distance, its gain k by 1/s^2 (the rate k M_i keeps its value as the cells' masses
scale by s^2) and its stopping threshold sqrt(epsilon) by s.

Refused, each with the key to change: the chained laws (their inputs are not bounded by the
design), a sign-law design without ``gains.u_max`` or whose top speed,
``sqrt(2) u_max + |q_0'|`` at the off-centre points, exceeds what the wheels allow there
(:func:`~optcoord.robotarium.arena.point_speed_limit`, with 5% to spare); per-link gain
settings; a shape, or a start, with two robots' points closer than the barrier keeps them
(:func:`~optcoord.robotarium.arena.safety_radius`); more than 50 robots; a limited sensing
range.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from optcoord.errors import SpecError
from optcoord.model.applications import CoverageProblem, FormationProblem
from optcoord.robotarium import arena

__all__ = ["RobotDesign", "coverage_design", "formation_design"]

SPARE = 0.95
"""The share of a speed limit a design may use."""


@dataclass(frozen=True)
class RobotDesign:
    """A design placed in the arena.

    Attributes
    ----------
    kind : ``formation`` or ``coverage``
    placement : Placement
    iterations : int
        Control steps the script runs at most.
    data : dict
        The script's numbers, by the names its law reads.
    reference : dict
        optcoord's simulation of the design in the arena: ``t``, ``poses`` (T, N, 3), and the
        figure of merit at its end (``shape_error`` or ``cost``).
    summary : dict
        What design.json records (placement, limits, iterations).
    """

    kind: str
    placement: arena.Placement
    iterations: int
    data: dict[str, Any]
    reference: dict[str, Any]
    summary: dict[str, Any]


def _closest(points: np.ndarray) -> tuple[float, int, int]:
    gaps = np.linalg.norm(points[:, None] - points[None], axis=-1) + np.diag(
        np.full(len(points), np.inf)
    )
    i, j = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
    return float(gaps[i, j]), int(min(i, j)), int(max(i, j))


def _require_spacing(points: np.ndarray, safety: float, source: str, key: str, what: str) -> None:
    if len(points) < 2:
        return
    gap, i, j = _closest(points)
    if gap < safety:
        raise SpecError(
            source,
            key,
            f"{what}: robots {i} and {j} are {gap:.3g} m apart in the arena, and the barrier "
            f"keeps their points {safety:.3g} m apart (make the design larger or sparser)",
        )


def _off_centre(poses: np.ndarray, offset: float) -> np.ndarray:
    return np.asarray(
        poses[:, :2] + offset * np.column_stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])])
    )


def _check_robots(n: int, source: str, key: str) -> None:
    if n > arena.MAX_ROBOTS:
        raise SpecError(source, key, f"{n} robots: the Robotarium has at most {arena.MAX_ROBOTS}")


def _formation_gains(problem: FormationProblem) -> dict[str, Any]:
    """The [gains] settings the script carries, or the refusal naming the key."""
    src = problem.source
    if problem.law != "sign":
        raise SpecError(
            src,
            "formation.law",
            "the Robotarium generator carries the linearised sign law; the chained form's "
            'inputs are not bounded by the design (use law = "sign")',
        )
    _check_robots(problem.n_agents, src, "formation.initial")
    gains = dict(problem.gains)
    if gains.get("objective", "balanced") not in ("balanced", "report"):
        raise SpecError(src, "gains.objective", "the generator carries balanced or report")
    defaults = {"link_cap": math.inf, "link_lower": 0.0, "link_weights": 1.0}
    for key, default in defaults.items():
        if key in gains and not (np.ndim(gains[key]) == 0 and gains[key] == default):
            raise SpecError(src, f"gains.{key}", "per-link settings are not carried (remove it)")
    if "u_max" not in gains:
        raise SpecError(
            src,
            "gains.u_max",
            "missing: Theorem 1 bounds the gains by the spread over the dwell time, not by a "
            "speed; the robots need a total gain of at most u_max",
        )
    return gains


def _placed_formation(problem: FormationProblem, placement: arena.Placement) -> FormationProblem:
    """The design in the arena's units (lengths and speeds times the scale)."""
    s, gains = placement.scale, problem.gains
    return dataclasses.replace(
        problem,
        offsets=s * problem.offsets,
        initial=placement.poses(problem.initial),
        start=placement.point(problem.start),
        velocity=s * problem.velocity,
        radius=s * problem.radius,
        gains={
            **gains,
            "u_max": s * gains["u_max"],
            "equal_gain": s * gains.get("equal_gain", 1.0),
        },
    )


def _require_speed(placed: FormationProblem, scale: float, limit: float) -> float:
    """The design's top point speed sqrt(2) u_max + |q_0'|, refused above ``limit``."""
    drift = float(np.linalg.norm(placed.velocity))
    speed = math.sqrt(2.0) * placed.gains["u_max"] + drift
    if speed > limit:
        room = (limit - drift) / (math.sqrt(2.0) * scale)
        hint = f"set gains.u_max <= {_floor3(room):g}" if room > 0 else "slow formation.velocity"
        raise SpecError(
            placed.source,
            "gains.u_max",
            f"the robots' points would move at up to {speed:.3g} m/s in the arena "
            f"(sqrt(2) u_max + |velocity|, at scale {scale:.3g}); the wheels allow "
            f"{limit:.3g} m/s at the off-centre distance {placed.radius:.3g} m: {hint}",
        )
    return speed


def _floor3(x: float) -> float:
    """x rounded down to 3 significant digits (a suggested limit that is within the limit)."""
    digits = 2 - math.floor(math.log10(x))
    return math.floor(x * 10**digits) / 10**digits


def formation_design(problem: FormationProblem) -> RobotDesign:
    """The sign-law formation placed in the arena (module docstring), with its reference."""
    from optcoord.jobs.registry import JOBS

    gains = _formation_gains(problem)
    job = JOBS["formation"]
    design_run = job.run(job.prepare(problem, {}))
    visits = [design_run.facts["poses"][..., :2], np.asarray(design_run.result.z)]
    placement = arena.fit(np.concatenate([v.reshape(-1, 2) for v in visits]))
    placed = _placed_formation(problem, placement)
    offset, src, n = placed.radius, problem.source, problem.n_agents
    limit = SPARE * arena.point_speed_limit(offset)
    speed = _require_speed(placed, placement.scale, limit)
    safety = arena.safety_radius(offset)
    c, sn = math.cos(placed.frame_heading), math.sin(placed.frame_heading)
    shape = placed.offsets @ np.array([[c, sn], [-sn, c]])
    _require_spacing(shape, safety + 0.02, src, "formation.size", "the shape")
    start = _off_centre(placed.initial, offset)
    _require_spacing(start, safety, src, "formation.initial", "the start")
    net = placed.network
    instants = net.switching_times(placed.horizon)
    data = {
        "N": placed.n_agents,
        "ITERATIONS": math.ceil(placed.horizon / arena.TIME_STEP),
        "INITIAL": placed.initial,
        "OFFSET": offset,
        "SAFETY_RADIUS": safety,
        "SPEED_LIMIT": limit,
        "MATRICES": [m.to_dense().astype(int) for m in net.matrices],
        "INSTANTS": instants,
        "INDEX": [net.index_at_instant(k) for k in range(instants.size)],
        "DENOMINATOR": max(net.dwell_upper, arena.TIME_STEP),
        "OBJECTIVE": gains.get("objective", "balanced"),
        "MARGIN": gains.get("margin", 0.05),
        "EQUAL_GAIN": placed.gains["equal_gain"],
        "U_MAX": placed.gains["u_max"],
        "EXCLUDE_TIES": True,
        "TIE_DISTANCE": 2.0 * placed.gains["u_max"] * arena.TIME_STEP,
        "START": placed.start,
        "VELOCITY": placed.velocity,
        "OFFSETS": shape,
    }
    # the sign law commutes with the placement (its bounds scale with the states, u_max and the
    # offsets with the lengths), so the placed design's run is the design's run, placed
    ref = {
        "t": design_run.facts["t"],
        "poses": placement.poses(design_run.facts["poses"].reshape(-1, 3)).reshape(-1, n, 3),
        "shape_error": placement.scale * float(design_run.result.formation_error[-1]),
        "holds": design_run.holds,
    }
    summary = {
        "scale": placement.scale,
        "shift": placement.shift,
        "off_centre_distance": offset,
        "safety_radius": safety,
        "top_speed": speed,
        "speed_limit": limit,
        "iterations": data["ITERATIONS"],
        "reference_shape_error": ref["shape_error"],
        "reference_holds": ref["holds"],
    }
    return RobotDesign("formation", placement, data["ITERATIONS"], data, ref, summary)


def _coverage_placement(problem: CoverageProblem) -> arena.Placement:
    """The placement of a coverage design, or the refusal naming the key."""
    src = problem.source
    if problem.law != "gradient":
        raise SpecError(
            src,
            "coverage.law",
            "the Robotarium generator carries the gradient law; the chained form's inputs "
            'are not bounded by the design (use law = "gradient")',
        )
    if np.isfinite(problem.sensing_range):
        raise SpecError(src, "coverage.sensing_range", "not carried to the Robotarium (remove it)")
    _check_robots(problem.n_agents, src, "coverage.initial")
    extent = np.concatenate(
        [problem.region, problem.initial[:, :2], _off_centre(problem.initial, problem.offset)]
    )
    placement = arena.fit(extent)
    offset = placement.scale * problem.offset
    start = _off_centre(placement.poses(problem.initial), offset)
    _require_spacing(start, arena.safety_radius(offset), src, "coverage.initial", "the start")
    return placement


def _placed_density(problem: CoverageProblem, placement: arena.Placement) -> Any:
    """phi at arena points: back to the design's plane first (None: uniform)."""
    from optcoord.jobs.coverage import density_of

    phi = density_of(problem)
    if phi is None:
        return None
    s, shift = placement.scale, placement.shift

    def placed(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return phi((x - shift[0]) / s, (y - shift[1]) / s)

    return placed


def coverage_design(problem: CoverageProblem) -> RobotDesign:
    """The gradient-law coverage placed in the arena (module docstring), with its reference."""
    from optcoord.apps.coverage import deploy_gradient
    from optcoord.apps.coverage_geometry import Polygon

    placement = _coverage_placement(problem)
    s = placement.scale
    offset = s * problem.offset
    hold = max(1, round(problem.sample_time / arena.TIME_STEP))
    region = Polygon(placement.point(problem.region))
    run = deploy_gradient(
        region,
        placement.poses(problem.initial),
        offset=offset,
        gain=problem.gain / s**2,
        sample_time=hold * arena.TIME_STEP,
        max_steps=problem.max_steps,
        epsilon=problem.epsilon * s**2,
        comm_range=s * problem.comm_range,
        density=_placed_density(problem, placement),
    )
    limit = SPARE * arena.point_speed_limit(offset)
    # the time the robots need: each sample lasts T_s, or longer when a step is clipped
    step = np.linalg.norm(np.diff(run.points, axis=0), axis=2).max(axis=1, initial=0.0)
    duration = float(np.sum(np.maximum(hold * arena.TIME_STEP, step / limit)))
    iterations = min(problem.max_steps * hold, math.ceil(1.3 * duration / arena.TIME_STEP) + 60)
    data = {
        "N": problem.n_agents,
        "ITERATIONS": iterations,
        "INITIAL": placement.poses(problem.initial),
        "OFFSET": offset,
        "SAFETY_RADIUS": arena.safety_radius(offset),
        "SPEED_LIMIT": limit,
        "REGION": region.vertices,
        "COMM_RANGE": s * problem.comm_range,
        "GAIN": problem.gain / s**2,
        "HOLD": hold,
        "STOP": max(s * math.sqrt(problem.epsilon), 1e-4),
        "HAS_DENSITY": problem.density is not None,
        "QUADRATURE_ORDER": 16,
        "SCALE": s,
        "SHIFT": placement.shift,
    }
    ref = {"t": run.t, "poses": run.poses, "cost": float(run.cost[-1]), "holds": run.success}
    summary = {
        "scale": s,
        "shift": placement.shift,
        "off_centre_distance": offset,
        "safety_radius": data["SAFETY_RADIUS"],
        "speed_limit": limit,
        "sample_steps": hold,
        "iterations": iterations,
        "reference_cost": ref["cost"],
        "reference_status": run.status,
        "reference_holds": ref["holds"],
    }
    return RobotDesign("coverage", placement, iterations, data, ref, summary)
