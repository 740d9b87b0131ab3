"""[formation] and [coverage] files: reading, the jobs, the commands and the campaign jobs,
against closed forms and the checkers' own geometry."""

import json
import math

import numpy as np
import pytest

from optcoord.cli import main
from optcoord.errors import SpecError
from optcoord.io.examples import example_path
from optcoord.io.problem_applications import (
    any_problem,
    coverage_from_dict,
    formation_from_dict,
    load_formation,
)
from optcoord.io.records import read_record
from optcoord.jobs.registry import JOBS
from verify.coverage import check_centroidal

RING3 = [[1, 1, 0], [0, 1, 1], [1, 0, 1]]


def _formation(**changes):
    table = {
        "law": "sign",
        "shape": "triangle",
        "size": 0.5,
        "initial": [[0.0, 0.0, 0.0], [1.0, 0.2, 1.0], [0.3, 1.1, -1.0]],
        "horizon": 20.0,
    }
    table.update(changes)
    network = {"matrices": [RING3], "dwell": 0.1, "periodic": True}
    return {"network": network, "formation": table, "gains": {}}


def _coverage(**changes):
    table = {
        "region": [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]],
        "initial": [[0.4, 0.4, 0.0], [1.3, 0.6, 0.5], [0.6, 1.3, 1.0]],
        "gain": 2.0,
        "epsilon": 1e-14,
        "max_steps": 4000,
    }
    table.update(changes)
    return {"coverage": table}


def test_the_shipped_hexagon_reaches_a_regular_hexagon():
    problem = load_formation(example_path("formation_hexagon.toml"))
    assert problem.n_agents == 6 and problem.shape == "hexagon"
    job = JOBS["formation"]
    outcome = job.run(job.prepare(problem, {}))
    assert outcome.holds, job.lines(outcome)
    z = outcome.result.z[-1]
    # a regular hexagon of circumradius 0.5: sides 0.5, short diagonals 0.5 sqrt(3), long 1.0
    gaps = np.sort(np.linalg.norm(z[:, None] - z[None], axis=-1)[np.triu_indices(6, 1)])
    expected = np.sort([0.5] * 6 + [0.5 * math.sqrt(3)] * 6 + [1.0] * 3)
    np.testing.assert_allclose(gaps, expected, rtol=0, atol=1e-9)
    assert set(outcome.verdicts) == {"gain_conditions", "lyapunov", "shape"}


def test_a_named_shape_is_the_regular_polygon_and_offsets_are_taken_as_given():
    problem = formation_from_dict(_formation())
    angles = np.deg2rad([0, 120, 240])
    np.testing.assert_allclose(
        problem.offsets, 0.5 * np.column_stack([np.cos(angles), np.sin(angles)]), atol=1e-15
    )
    given = [[0, 0], [1, 0], [0, 1]]
    data = _formation(offsets=given)
    del data["formation"]["shape"], data["formation"]["size"]
    assert formation_from_dict(data).offsets.tolist() == given


@pytest.mark.parametrize(
    ("changes", "key", "words"),
    [
        ({"law": "zigzag"}, "formation.law", "expected one of sign, chained"),
        ({"shape": "hexagon"}, "formation.shape", "a hexagon has 6 vertices and the network has 3"),
        ({"offsets": [[0, 0]] * 3}, "formation.shape", "exactly one of `shape` or `offsets`"),
        ({"initial": [[0, 0, 0]] * 3}, "formation.initial", "robots 0 and 1 start at the same"),
        ({"initial": [[0, 0, 0]]}, "formation.initial", "expected a list of 3"),
        ({"size": -1.0}, "formation.size", "expected a number > 0"),
        ({"size": 1e200}, "formation.size", "within +-1e+150"),
        ({"horizon": float("nan")}, "formation.horizon", "expected a finite number"),
        ({"informed": [7]}, "formation.informed[0]", "robot index in 0..2"),
        ({"colour": "red"}, "formation.colour", "unknown key"),
        ({"law": "chained"}, "gains", "sets its own observer gains"),
    ],
)
def test_formation_files_are_refused_with_the_key(changes, key, words):
    with pytest.raises(SpecError) as err:
        formation_from_dict(_formation(**changes), source="f.toml")
    assert err.value.key == key and words in str(err.value), str(err.value)


def test_the_chained_law_needs_a_moving_leader_and_the_sign_law_no_delays():
    data = _formation(law="chained")
    del data["gains"]
    with pytest.raises(SpecError, match="non-zero velocity"):
        formation_from_dict(data)
    delayed = _formation()
    delayed["network"]["delay"] = 0.05
    with pytest.raises(SpecError, match="Theorem 1: no delays"):
        formation_from_dict(delayed)


def test_the_chained_law_runs_with_its_observer_verdicts():
    data = _formation(law="chained", velocity=[0.2, 0.0], horizon=20.0)
    data["network"]["matrices"] = [[[1, 1, 1], [1, 1, 1], [1, 1, 1]]]
    del data["gains"]
    problem = formation_from_dict(data)
    job = JOBS["formation"]
    outcome = job.run(job.prepare(problem, {"tolerance": 0.05}))
    assert set(outcome.verdicts) == {"observers", "shape"}
    assert outcome.verdicts["observers"].holds
    lead = outcome.result.leader[-1]
    final = outcome.result.poses[-1, :, :2] - lead[:2]
    placed = problem.offsets  # the leader heads along x: the frame is the plane's
    assert lead[2] == 0.0
    err = float(np.linalg.norm(final - placed, axis=1).max())
    assert outcome.verdicts["shape"].holds == (err <= 0.05)
    assert job.summary(outcome)["spread_final"] == pytest.approx(err, rel=1e-12)


def test_a_coverage_of_an_l_reaches_the_centres_of_its_three_squares():
    """Three robots in the L of three unit squares: the centres of the squares are centroidal
    (their Voronoi cells are the squares), with J = 3 x 1/12."""
    problem = coverage_from_dict(_coverage())
    job = JOBS["coverage"]
    outcome = job.run(job.prepare(problem, {}))
    assert outcome.holds, job.lines(outcome)
    points = outcome.result.points[-1]
    np.testing.assert_allclose(points, [[0.5, 0.5], [1.5, 0.5], [0.5, 1.5]], atol=1e-5)
    assert outcome.result.cost[-1] == pytest.approx(0.25, rel=1e-8)
    assert set(outcome.verdicts) == {"cost", "centroidal"}


def test_a_coverage_density_is_checked_by_the_checkers_own_quadrature():
    data = _coverage(
        region=[[0, 0], [2, 0], [2, 2], [0, 2]],
        initial=[[0.3, 0.3, 0.0], [1.6, 0.4, 0.0], [0.5, 1.5, 0.0], [1.5, 1.6, 0.0]],
        density="exp(-((x - 1.5)**2 + (y - 1.5)**2))",
        epsilon=1e-12,
    )
    problem = coverage_from_dict(data)
    job = JOBS["coverage"]
    outcome = job.run(job.prepare(problem, {}))
    assert outcome.holds, job.lines(outcome)  # the claimed costs agree to 1e-9 relative
    uniform = check_centroidal(
        outcome.result.points[-1], data["coverage"]["region"], tolerance=1e-3
    )
    assert not uniform.holds  # a density moves the centroids: the check is not blind to it


@pytest.mark.parametrize(
    ("changes", "key", "words"),
    [
        ({"region": [[0, 0], [2, 2], [2, 0], [0, 2]]}, "coverage.region", "simple polygon"),
        ({"region": [[0, 0], [1, 1]]}, "coverage.region", "expected >= 3"),
        ({"sensing_range": 0.5}, "coverage.sensing_range", "convex region"),
        ({"density": "__import__('os')"}, "coverage.density", ""),
        ({"max_steps": 10**9}, "coverage.max_steps", "at most"),
        ({"law": "lloyd"}, "coverage.law", "expected one of gradient, chained"),
        ({"gain": 0}, "coverage.gain", "expected a number > 0"),
        ({"region": [[0, 0]] * 10_001}, "coverage.region", "at most 10000 vertices"),
        # squared, 1.3e154 overflows a float: areas and distances multiply two coordinates
        ({"region": [[1.3e154, 0], [3, 0], [3, 1], [0, 2]]}, "coverage.region", "within +-1e+150"),
        ({"initial": [[1e200, 0, 0]]}, "coverage.initial", "within +-1e+150"),
    ],
)
def test_coverage_files_are_refused_with_the_key(changes, key, words):
    with pytest.raises(SpecError) as err:
        coverage_from_dict(_coverage(**changes), source="c.toml")
    assert err.value.key == key and words in str(err.value), str(err.value)


def test_the_commands_write_their_run_directories(tmp_path, capsys):
    out = tmp_path / "hexagon"
    assert main(["formation", str(example_path("formation_hexagon.toml")), "--out", str(out)]) == 0
    summary = json.loads((out / "formation.json").read_text())
    assert summary["holds"] and summary["verdicts"]["shape"]["holds"]
    record = read_record(out / "poses.npz")
    assert record.x.shape[1:] == (6, 3) and record.u.shape[1:] == (6, 2)
    # the record's inputs move each pose to the next (straight steps): v dt along the heading
    step = np.diff(record.x[:, :, :2], axis=0)
    along = step[..., 0] * np.cos(record.x[:-1, :, 2]) + step[..., 1] * np.sin(record.x[:-1, :, 2])
    np.testing.assert_allclose(along, record.u[:-1, :, 0] * np.diff(record.t)[:, None], atol=1e-12)
    cov = tmp_path / "l"
    assert main(["coverage", str(example_path("coverage_l_shape.toml")), "--out", str(cov)]) == 0
    assert (cov / "coverage.png").stat().st_size > 10_000
    assert "HOLDS: the cost fell" in capsys.readouterr().out


def test_a_formation_file_given_to_another_command_says_which_to_run(tmp_path, capsys):
    path = example_path("formation_hexagon.toml")
    assert main(["synth", "gains", str(path), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "run it with `optcoord formation`" in err
    assert main(["coverage", str(path), "--out", str(tmp_path / "y")]) == 2
    assert "a coverage file has a [coverage] table" in capsys.readouterr().err


def test_formation_and_coverage_are_campaign_jobs(tmp_path):
    from optcoord.campaign.generator import draw_problem
    from optcoord.campaign.spec import load_campaign
    from optcoord.campaign.tasks import run_task

    base = tmp_path / "hexagon.toml"
    base.write_text(example_path("formation_hexagon.toml").read_text())
    spec = tmp_path / "c.toml"
    spec.write_text(
        '[campaign]\nseeds = 2\nproblem = "hexagon.toml"\ninitial = [-1.5, 1.5]\n\n'
        '[[methods]]\njob = "formation"\nhorizon = 40.0\n'
    )
    campaign = load_campaign(spec)
    first, _ = draw_problem(campaign, 0)
    poses = np.array(first["formation"]["initial"])
    assert poses.shape == (6, 3) and np.all(np.abs(poses[:, :2]) <= 1.5)
    assert np.all((-np.pi <= poses[:, 2]) & (poses[:, 2] < np.pi))
    assert any_problem(first).n_agents == 6
    row = run_task(campaign, 0, 0)
    assert row["status"] == "completed" and row["holds"] and row["reached"]
    assert row["spread_final"] <= 1e-6
    text = spec.read_text().replace('"formation"', '"coverage"').replace("horizon = 40.0\n", "")
    spec.write_text(text)
    with pytest.raises(SpecError, match="coverage runs on a coverage problem"):
        load_campaign(spec)


def test_a_moving_sign_formation_keeps_its_shape_in_the_moving_frame():
    """q_0' = (0.1, 0.1): the frame turns by 45 degrees, and the shape with it."""
    data = _formation(velocity=[0.1, 0.1], horizon=25.0, offsets=[[0.4, 0], [0, 0.4], [-0.4, 0]])
    del data["formation"]["shape"], data["formation"]["size"]
    data["gains"] = {"u_max": 0.5}
    problem = formation_from_dict(data)
    assert problem.frame_heading == pytest.approx(math.pi / 4, abs=1e-15)
    job = JOBS["formation"]
    outcome = job.run(job.prepare(problem, {}))
    assert outcome.holds, job.lines(outcome)
    z = outcome.result.z[-1]
    c = s = math.sqrt(0.5)
    placed = np.array(problem.offsets) @ np.array([[c, s], [-s, c]])
    centred = (z - z.mean(axis=0)) - (placed - placed.mean(axis=0))
    assert float(np.abs(centred).max()) < 1e-9
    assert job.summary(outcome)["reached"] is True


def test_the_chained_coverage_law_runs_from_a_file_with_its_centroid_verdict():
    data = _coverage(
        region=[[0, 0], [2, 0], [2, 2], [0, 2]],
        initial=[[0.3, 0.4, 0.1], [1.6, 0.5, -0.2], [0.6, 1.5, 0.3]],
        law="chained",
        max_steps=300,
    )
    problem = coverage_from_dict(data)
    job = JOBS["coverage"]
    outcome = job.run(job.prepare(problem, {"tolerance": 1e-3}))
    assert set(outcome.verdicts) == {"centroidal"}  # no monotone cost is claimed
    assert outcome.status in ("converged", "max_steps", "singular")
    final = outcome.result.poses[-1, :, :2]
    gap = float(np.linalg.norm(final - outcome.result.centroids[-1], axis=1).max())
    assert outcome.verdicts["centroidal"].holds == (gap <= 1e-3 + 1e-9)
    summary = job.summary(outcome)
    assert summary["steps"] == outcome.result.t.size - 1
    assert summary["cost_final"] == pytest.approx(outcome.result.cost[-1])
