"""``optcoord robotarium FILE --out DIR [--simulate]``: a Robotarium experiment from a formation
or coverage file (docs/robotarium.md).

DIR receives ``main.py`` (what the testbed runs: :mod:`optcoord.robotarium.scripts`) and
``design.json`` (the placement, the limits, optcoord's reference figure).  With ``simulate``,
main.py runs here in the Robotarium's own simulator (``rps``, the optional dependency group
``optcoord[robotarium]``), headless, in a separate process; its poses come back as a record
(``robot_poses.npz``, docs/records.md) and are checked by :mod:`verify`:

* the robots kept apart: no two centres ever within a robot's diameter (0.11 m);
* the simulator's own report: no iteration over the actuator limits, no collision, no robot
  outside the arena (its estimated real time is the witness);
* the end against optcoord's simulation of the placed design: the shape error of the robots'
  off-centre points within :data:`SHAPE_TOLERANCE` of the reference's, or the coverage cost of
  the final points (the checker's own cells) within :data:`COST_RTOL` of the reference's.

The robots differ from the reference by the simulator's Euler steps of 0.033 s, by the
barrier certificate where robots come close, by the wheel-speed scaling and by the control
step's quantisation of the switching instants; the tolerances state how much of that is
accepted.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from optcoord._version import __version__
from optcoord.errors import OptcoordError
from optcoord.io.staged_output import staged_directory, write_json
from optcoord.model.applications import CoverageProblem, FormationProblem
from optcoord.robotarium import arena
from optcoord.robotarium.designs import RobotDesign, coverage_design, formation_design
from optcoord.robotarium.scripts import COVERAGE_LAW, FORMATION_LAW, script
from verify.coverage import coverage_cost
from verify.formation import check_separation, shape_error
from verify.testbed import check_close_to, check_testbed_report
from verify.verdict import Verdict

__all__ = [
    "COST_RTOL",
    "SHAPE_TOLERANCE",
    "SIMULATION_TIMEOUT",
    "Experiment",
    "experiment",
    "simulate",
    "write_experiment",
]

SHAPE_TOLERANCE = 0.01
"""Metres the robots' final shape error may exceed the reference's."""
COST_RTOL = 0.02
"""Relative difference allowed between the robots' final coverage cost and the reference's."""
SIMULATION_TIMEOUT = 1800.0
"""Seconds the simulator may run main.py."""


@dataclass(frozen=True)
class Experiment:
    """A generated experiment: its design, the script, and (after :func:`simulate`) the run."""

    design: RobotDesign
    main: str
    problem: FormationProblem | CoverageProblem
    verdicts: dict[str, Verdict] | None = None
    poses: dict[str, np.ndarray] | None = None
    output: str = ""

    @property
    def holds(self) -> bool:
        return self.verdicts is not None and all(v.holds for v in self.verdicts.values())


def experiment(problem: FormationProblem | CoverageProblem) -> Experiment:
    """Place the design and write its script (refusals: :mod:`optcoord.robotarium.designs`)."""
    if isinstance(problem, FormationProblem):
        design = formation_design(problem)
        law, title, extra = FORMATION_LAW, f"a {problem.shape} formation, sign law", ""
    else:
        design = coverage_design(problem)
        law, title = COVERAGE_LAW, f"coverage of a {len(problem.region)}-vertex region"
        extra = _density_code(problem)
    header = {
        "TITLE": f"{title}, {problem.n_agents} robots",
        "VERSION": __version__,
        "SOURCE": Path(problem.source).name,
        "SCALE": f"{design.placement.scale:.6g}",
    }
    return Experiment(design, script(law, design.data, header, extra), problem)


def _density_code(problem: CoverageProblem) -> str:
    """``density(x, y)`` in the arena's coordinates, from the file's expression (printed by
    sympy from the parsed, whitelisted tree: nothing of the file is copied as code)."""
    if problem.density is None:
        return ""
    import sympy
    from sympy.printing.numpy import NumPyPrinter

    x, y = sympy.symbols("x y", real=True)
    code = NumPyPrinter().doprint(problem.density.to_sympy({"x": x, "y": y}))
    code = code.replace("numpy.", "np.")
    return (
        "def density(x, y):\n"
        '    """The design\'s density phi at arena points: back to the design\'s plane first."""\n'
        "    x, y = (x - SHIFT[0]) / SCALE, (y - SHIFT[1]) / SCALE\n"
        f"    return np.broadcast_to(np.asarray({code}, dtype=float), np.shape(x))\n"
    )


def simulate(found: Experiment, *, timeout: float = SIMULATION_TIMEOUT) -> Experiment:
    """Run main.py in rps here (a separate process, headless) and check the robots.

    Raises
    ------
    OptcoordError
        rps is not installed, or main.py failed or ran out of time (its last lines quoted).
    """
    with tempfile.TemporaryDirectory(prefix="optcoord-robotarium-") as tmp:
        main, poses_file = Path(tmp) / "main.py", Path(tmp) / "poses.npz"
        main.write_text(found.main)
        env = {**os.environ, "OPTCOORD_POSES": str(poses_file), "MPLBACKEND": "Agg"}
        try:
            done = subprocess.run(
                [sys.executable, str(main)],
                cwd=tmp,
                env=env,
                capture_output=True,
                text=True,
                timeout=timeout,
                check=False,
            )
        except subprocess.TimeoutExpired:
            raise OptcoordError(f"main.py ran over {timeout:g} s in the simulator") from None
        if done.returncode != 0:
            tail = " | ".join((done.stderr or done.stdout).strip().splitlines()[-3:])
            if "No module named 'rps'" in done.stderr:
                tail = (
                    "the Robotarium simulator is not installed (pip install 'optcoord[robotarium]')"
                )
            raise OptcoordError(f"main.py failed in the simulator: {tail}")
        with np.load(poses_file) as data:
            poses = {k: np.asarray(data[k]) for k in ("t", "poses", "velocities")}
    verdicts = _verdicts(found, poses, done.stdout)
    return Experiment(found.design, found.main, found.problem, verdicts, poses, done.stdout)


def _points(poses: np.ndarray, offset: float) -> np.ndarray:
    """The off-centre points (N, 2) of poses (N, 3)."""
    return poses[:, :2] + offset * np.column_stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])])


def _verdicts(found: Experiment, run: dict[str, np.ndarray], output: str) -> dict[str, Verdict]:
    design, q = found.design, run["poses"]
    points = _points(q[-1], design.data["OFFSET"])
    verdicts = {
        "separation": check_separation(run["t"], q[:, :, :2], distance=arena.ROBOT_DIAMETER),
        "testbed": check_testbed_report(output),
    }
    if design.kind == "formation":
        err = shape_error(points, design.data["OFFSETS"], 0.0)
        verdicts["shape"] = check_close_to(
            "final shape error against optcoord's",
            err,
            design.reference["shape_error"],
            atol=SHAPE_TOLERANCE,
        )
    elif isinstance(problem := found.problem, CoverageProblem):
        cost = coverage_cost(
            points,
            design.data["REGION"],
            comm_range=design.data["COMM_RANGE"],
            density=_arena_density_text(problem, design),
        )
        verdicts["cost"] = check_close_to(
            "final coverage cost against optcoord's",
            cost,
            design.reference["cost"],
            rtol=COST_RTOL,
        )
    return verdicts


def _arena_density_text(problem: CoverageProblem, design: RobotDesign) -> str | None:
    """The density as an expression of arena coordinates, for the checker's own reading."""
    if problem.density is None:
        return None
    import sympy

    s, (sx, sy) = design.placement.scale, design.placement.shift
    x, y = sympy.symbols("x y", real=True)
    placed = problem.density.to_sympy({"x": (x - float(sx)) / s, "y": (y - float(sy)) / s})
    return str(sympy.sstr(placed))


def plot_robots(found: Experiment) -> Any:
    """The arena, the region or the shape asked for, the robots' paths in the simulator and
    their final frame (dots: centres; crosses: off-centre points)."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    if found.poses is None:
        raise ValueError("plot_robots: the experiment has not been simulated")
    q, data = found.poses["poses"], found.design.data
    fig = Figure(figsize=(8, 5.4))
    ax = fig.subplots()
    x0, x1, y0, y1 = arena.ARENA
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="black"))
    if found.design.kind == "coverage":
        region = np.asarray(data["REGION"])
        ax.fill(region[:, 0], region[:, 1], alpha=0.12, color="tab:blue")
    for i in range(q.shape[1]):
        ax.plot(q[:, i, 0], q[:, i, 1], linewidth=0.8)
    ax.plot(q[0, :, 0], q[0, :, 1], "k^", markersize=4)
    ax.plot(q[-1, :, 0], q[-1, :, 1], "ko", markersize=5)
    tip = _points(q[-1], data["OFFSET"])
    ax.plot(tip[:, 0], tip[:, 1], "x", color="tab:red")
    ax.set_aspect("equal")
    ax.set_title(
        f"{found.design.kind} in the Robotarium simulator: start (triangles), the last frame "
        f"at t = {found.poses['t'][-1]:.1f} s (dots)",
        fontsize=9,
    )
    fig.tight_layout()
    return fig


def write_experiment(directory: str | Path, found: Experiment) -> list[str]:
    """Write main.py, design.json and (after a simulation) robot_poses.npz and robots.png,
    whole or not at all; the names written."""
    from optcoord.io.figures import figure_png
    from optcoord.io.records import write_record
    from optcoord.model.records import Record

    info: dict[str, Any] = {"kind": found.design.kind, "source": found.problem.source}
    info.update(found.design.summary)
    names = ["main.py", "design.json"]
    if found.verdicts is not None:
        info["verdicts"] = {k: v.to_dict() for k, v in found.verdicts.items()}
        info["holds"] = found.holds
    with staged_directory(directory) as stage:
        (stage / "main.py").write_text(found.main)
        if found.poses is not None:
            run = found.poses
            where = f"{directory}/robot_poses.npz"
            record = Record.from_arrays(run["t"], run["poses"], run["velocities"], source=where)
            write_record(stage / "robot_poses.npz", record)
            (stage / "robots.png").write_bytes(figure_png(plot_robots(found)))
            names += ["robot_poses.npz", "robots.png"]
        plain = json.loads(json.dumps(info, default=_plain))
        write_json(stage / "design.json", plain, null_non_finite=True)
    return names


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(type(value).__name__)
