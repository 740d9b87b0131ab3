"""Robotarium experiments: the arena's limits against brute force, the generated script's laws
against optcoord's and the checkers', refusals, and the shipped designs run in rps."""

import ast
import dataclasses
import importlib.util
import json
import math

import numpy as np
import pytest

from optcoord.cli import main
from optcoord.consensus.gain_settings import GainSettings
from optcoord.consensus.gains import GainSynthesizer
from optcoord.errors import OptcoordError, SpecError
from optcoord.io.examples import example_path
from optcoord.io.problem_applications import load_coverage, load_formation
from optcoord.io.records import read_record
from optcoord.model.network import SwitchingSequence
from optcoord.robotarium import arena
from optcoord.robotarium.experiment import Experiment, experiment, simulate
from optcoord.robotarium.scripts import literal
from tests.robotarium_env import require_rps
from verify.coverage import cell_moments as checker_moments
from verify.coverage import coverage_cell_pieces
from verify.coverage_density import density_function, density_moments
from verify.testbed import check_testbed_report, read_testbed_report

ALLOWED_IMPORTS = {"math", "os", "numpy", "scipy", "rps"}


@pytest.fixture(scope="module")
def hexagon():
    return experiment(load_formation(example_path("formation_hexagon.toml")))


@pytest.fixture(scope="module")
def l_shape():
    return experiment(load_coverage(example_path("coverage_l_shape.toml")))


def _module(found: Experiment, tmp_path, name):
    require_rps()
    path = tmp_path / f"{name}.py"
    path.write_text(found.main)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("offset", [0.02, 0.05, 0.1])
def test_the_point_speed_limit_is_the_wheels_limit_at_the_worst_heading(offset):
    phi = np.linspace(0, 2 * np.pi, 20_001)  # the point's direction relative to the heading
    v, w = np.cos(phi), np.sin(phi) / offset  # for |u| = 1
    wheel = np.maximum(np.abs(v - arena.BASE_LENGTH / 2 * w), np.abs(v + arena.BASE_LENGTH / 2 * w))
    slowest = arena.MAX_WHEEL_SPEED * arena.WHEEL_RADIUS / wheel.max()
    assert arena.point_speed_limit(offset) == pytest.approx(slowest, rel=1e-8)


def test_a_design_is_placed_inside_the_arena_and_never_enlarged():
    small = np.array([[0.0, 0.0], [1.0, 0.5]])
    placed = arena.fit(small)
    assert placed.scale == 1.0
    np.testing.assert_allclose(placed.point(small).mean(axis=0), [0.0, 0.0], atol=1e-15)
    big = np.array([[0.0, 0.0], [29.0, 3.0]])
    placed = arena.fit(big)
    corners = placed.point(big)
    assert placed.scale == pytest.approx((3.2 - 2 * arena.MARGIN) / 29.0, rel=1e-15)
    assert corners[:, 0].min() == pytest.approx(-1.6 + arena.MARGIN, abs=1e-12)
    assert corners[:, 0].max() == pytest.approx(1.6 - arena.MARGIN, abs=1e-12)


def test_literals_read_back_exactly():
    value = [0.1, 1 / 3, math.inf, -math.inf, 5, True, "a'b", np.array([[1e-300, 2.5]])]
    text = literal(value)
    assert eval(text, {"math": math}) == [
        0.1,
        1 / 3,
        math.inf,
        -math.inf,
        5,
        True,
        "a'b",
        [[1e-300, 2.5]],
    ]
    with pytest.raises(ValueError, match="NaN"):
        literal(math.nan)


@pytest.mark.parametrize("found", ["hexagon", "l_shape"])
def test_the_script_imports_only_numpy_scipy_and_rps(found, request):
    tree = ast.parse(request.getfixturevalue(found).main)
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            names.add(node.module.split(".")[0])
    assert names <= ALLOWED_IMPORTS and {"numpy", "rps"} <= names


@pytest.mark.parametrize("objective", ["balanced", "report"])
def test_the_scripts_gains_are_optcoords_theorem_1_gains(hexagon, tmp_path, objective):
    script = _module(hexagon, tmp_path, f"hexagon_{objective}")
    script.OBJECTIVE = objective
    rng = np.random.default_rng(7)
    n = script.N
    for trial in range(40):
        matrix = (rng.random((n, n)) < 0.4).astype(int)
        np.fill_diagonal(matrix, 1)
        w = rng.normal(size=(n, 2))
        if trial % 3 == 0:  # ties: equal coordinates, and agents equal in every coordinate
            w[1, 0] = w[2, 0]
            w[3] = w[4]
        if trial % 5 == 0:
            w[:, 1] = 0.25  # every agent in case 1 on the second coordinate
        settings = GainSettings(
            objective=objective,
            margin=script.MARGIN,
            equal_gain=script.EQUAL_GAIN,
            u_max=script.U_MAX,
        )
        sequence = SwitchingSequence([matrix], script.DENOMINATOR, periodic=True)
        expected = GainSynthesizer(sequence, settings=settings).synthesize(0, 0.0, w).alpha
        links = matrix.astype(bool)
        np.fill_diagonal(links, False)
        ties = settings.tie_tolerance * (1.0 + float(np.abs(w).max()))
        got = script.theorem1_gains(w, links, ties=ties)
        dense = expected.toarray() if hasattr(expected, "toarray") else np.asarray(expected)
        np.testing.assert_allclose(got, dense, rtol=1e-13, atol=1e-15)


def test_the_scripts_cells_are_the_checkers(l_shape, tmp_path):
    script = _module(l_shape, tmp_path, "l_shape")
    region = np.asarray(script.REGION)
    rng = np.random.default_rng(3)
    lo, hi = region.min(axis=0), region.max(axis=0)
    for comm in (math.inf, 0.8):
        script.COMM_RANGE = comm
        points = rng.uniform(lo, hi, (8, 2))
        pieces = coverage_cell_pieces(points, region, comm_range=comm)
        for cell, parts, p in zip(script.cells(points), pieces, points, strict=True):
            mass, centroid = script.moments(cell)
            if not parts:
                assert mass == 0.0
                continue
            ref = [checker_moments(c, p) for c in parts]
            ref_mass = sum(m for m, _, _ in ref)
            assert mass == pytest.approx(ref_mass, rel=1e-12)
            np.testing.assert_allclose(
                centroid, sum(m * c for m, c, _ in ref) / ref_mass, atol=1e-12
            )
    script.COMM_RANGE = math.inf
    script.HAS_DENSITY = True
    text = "exp(-((x + 0.5)**2 + (y - 0.2)**2))"
    script.density = density_function(text)
    points = rng.uniform(lo, hi, (8, 2))
    pieces = coverage_cell_pieces(points, region)
    for cell, parts, p in zip(script.cells(points), pieces, points, strict=True):
        mass, centroid = script.moments(cell)
        if not parts:
            assert mass == 0.0
            continue
        ref = [density_moments(c, p, script.density) for c in parts]
        ref_mass = sum(m for m, _, _ in ref)
        assert mass == pytest.approx(ref_mass, rel=1e-9)
        np.testing.assert_allclose(centroid, sum(m * c for m, c, _ in ref) / ref_mass, atol=1e-9)


@pytest.mark.parametrize(
    ("edit", "key", "words"),
    [
        (
            lambda t: t.replace('law = "sign"', 'law = "chained"\nvelocity = [0.1, 0]').split(
                "[gains]"
            )[0],
            "formation.law",
            "carries the linearised sign law",
        ),
        (lambda t: t.replace("u_max = 0.06", ""), "gains.u_max", "missing"),
        (lambda t: t.replace("size = 0.5", "size = 0.1"), "formation.size", "the barrier keeps"),
        (
            lambda t: t.replace("u_max = 0.06", 'u_max = 0.06\nobjective = "fastest"'),
            "gains.objective",
            "balanced or report",
        ),
        (
            lambda t: t.replace("u_max = 0.06", "u_max = 0.06\nlink_cap = 0.01"),
            "gains.link_cap",
            "per-link",
        ),
    ],
)
def test_designs_the_robots_cannot_follow_are_refused(tmp_path, edit, key, words):
    path = tmp_path / "f.toml"
    path.write_text(edit(example_path("formation_hexagon.toml").read_text()))
    with pytest.raises(SpecError) as err:
        experiment(load_formation(path))
    assert err.value.key == key and words in str(err.value), str(err.value)


def test_a_design_too_fast_is_refused_with_a_u_max_that_is_accepted(tmp_path):
    text = example_path("formation_hexagon.toml").read_text()
    path = tmp_path / "f.toml"
    path.write_text(text.replace("u_max = 0.06", "u_max = 0.5"))
    with pytest.raises(SpecError) as err:
        experiment(load_formation(path))
    suggested = float(str(err.value).rpartition("set gains.u_max <= ")[2])
    # sqrt(2) u_max must stay within 95% of the wheels' limit at b = 0.05 (scale 1)
    largest = 0.95 * 0.2 / math.sqrt(1 + (0.105 / 0.1) ** 2) / math.sqrt(2)
    assert largest * 0.99 <= suggested <= largest
    path.write_text(text.replace("u_max = 0.06", f"u_max = {suggested!r}"))
    found = experiment(load_formation(path))
    assert found.design.summary["top_speed"] <= found.design.summary["speed_limit"]


def test_coverage_designs_the_generator_does_not_carry_are_refused(tmp_path):
    text = example_path("coverage_l_shape.toml").read_text()
    for change, key in (
        (text.replace("gain = 2.0", 'gain = 2.0\nlaw = "chained"'), "coverage.law"),
        (text.replace("[0.7, 0.3, 1.0]", "[0.34, 0.3, 1.0]"), "coverage.initial"),
    ):
        path = tmp_path / "c.toml"
        path.write_text(change)
        with pytest.raises(SpecError) as err:
            experiment(load_coverage(path))
        assert err.value.key == key, str(err.value)


def test_the_simulators_report_is_read(tmp_path):
    text = (
        "##### DEBUG OUTPUT #####\nYour simulation will take approximately 12 real seconds when "
        "deployed on the Robotarium. \n\n\t Simulation had 3 iteration(s) where robots collided."
        "\n\n\t Simulation had 185 iteration(s) where the actuator limits were exceeded."
    )
    assert read_testbed_report(text) == {
        "seconds": 12,
        "actuator": 185,
        "collision": 3,
        "boundary": 0,
    }
    verdict = check_testbed_report(text)
    assert not verdict.holds and "185 actuator" in verdict.message


def test_a_failing_script_is_reported_with_its_last_lines(hexagon):
    broken = Experiment(
        hexagon.design, "import sys\nsys.exit('no robots today')\n", hexagon.problem
    )
    with pytest.raises(OptcoordError, match="no robots today"):
        simulate(broken)


@pytest.mark.parametrize(
    ("name", "figure"),
    [("formation_hexagon.toml", "shape"), ("coverage_l_shape.toml", "cost")],
)
def test_the_shipped_designs_run_on_the_robotarium_simulator(tmp_path, capsys, name, figure):
    """6 robots in a hexagon, 8 covering an L: collision-free, no actuator-limit iteration, and
    the end within the stated tolerance of optcoord's own simulation."""
    require_rps()
    out = tmp_path / "robots"
    assert main(["robotarium", str(example_path(name)), "--out", str(out), "--simulate"]) == 0
    design = json.loads((out / "design.json").read_text())
    assert design["holds"] and design["reference_holds"]
    verdicts = design["verdicts"]
    assert verdicts["testbed"]["witness"]["actuator"] == 0
    assert verdicts["testbed"]["witness"]["collision"] == 0
    assert verdicts["separation"]["witness"]["distance"] > 0.11
    assert verdicts[figure]["holds"]
    record = read_record(out / "robot_poses.npz")
    assert record.x.shape[2] == 3 and record.u.shape[2] == 2
    assert (out / "robots.png").stat().st_size > 10_000
    assert "main.py of" in capsys.readouterr().out


def test_a_density_is_carried_as_code_of_the_arena_coordinates(tmp_path):
    density = 'density = "exp(-((x - 2)**2 + (y - 0.5)**2)) + 0.5*abs(sin(x))"'
    text = example_path("coverage_l_shape.toml").read_text()
    text = text.replace("gain = 2.0", f"gain = 2.0\n{density}").replace("3000", "20")
    path = tmp_path / "dense.toml"
    path.write_text(text)
    found = experiment(load_coverage(path))
    script = _module(found, tmp_path, "dense")
    assert script.HAS_DENSITY
    rng = np.random.default_rng(5)
    design = rng.uniform([0, 0], [3, 2], (50, 2))
    placed = found.design.placement.point(design)
    expected = np.exp(-((design[:, 0] - 2) ** 2 + (design[:, 1] - 0.5) ** 2)) + 0.5 * np.abs(
        np.sin(design[:, 0])
    )
    np.testing.assert_allclose(script.density(placed[:, 0], placed[:, 1]), expected, rtol=1e-14)
    assert script.density(np.zeros(3), np.zeros(3)).shape == (3,)


def test_the_reference_is_the_placed_designs_own_run(tmp_path):
    """The formation's reference is its design run mapped into the arena: the same as running
    the placed design (a design four times the arena's size, placed at scale ~1/4)."""
    from optcoord.jobs.registry import JOBS
    from optcoord.robotarium.designs import _placed_formation, formation_design

    text = example_path("formation_hexagon.toml").read_text()
    text = text.replace("size = 0.5", "size = 2.0").replace("u_max = 0.06", "u_max = 0.24")
    path = tmp_path / "big.toml"
    path.write_text(text)
    big = load_formation(path)
    big = dataclasses.replace(big, initial=big.initial * [4, 4, 1], radius=0.2)
    design = formation_design(big)
    assert 0.2 < design.placement.scale < 0.3
    placed = _placed_formation(big, design.placement)
    job = JOBS["formation"]
    run = job.run(job.prepare(placed, {}))
    np.testing.assert_allclose(design.reference["poses"], run.facts["poses"], atol=1e-9)
    assert design.reference["shape_error"] == pytest.approx(
        float(run.result.formation_error[-1]), abs=1e-12
    )
    assert design.reference["holds"] == run.holds
