import json

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from optcoord.errors import SpecError
from optcoord.io.problem_file import SCHEMA, load_problem, problem_from_dict
from optcoord.io.problem_game import GAME_SCHEMA

GOOD = {
    "network": {
        "matrices": [[[1, 0, 0], [1, 1, 0], [0, 0, 1]], [[1, 0, 1], [0, 1, 0], [0, 0, 1]]],
        "dwell": [0.1, 0.2],
        "periodic": True,
        "delay": 0.05,
        "leader": [1, 0, 0],
    },
    "leader_signal": {"x0": ["2*cos(t) + 3*cos(2*t)"]},
    "agents": [
        {"preset": "scalar_linear", "params": {"a": 2.0}, "initial": [0.1]},
        {"preset": "single_integrator", "count": 2, "initial": [[0.2], [0.3]]},
    ],
    "cost": {"Q": 1.0, "R": [0.25, 0.5, 1.0]},
}


def test_good_problem_round_trip_toml_and_json(tmp_path):
    toml = tmp_path / "p.toml"
    toml.write_text(
        "[network]\n"
        "matrices = [[[1,0,0],[1,1,0],[0,0,1]], [[1,0,1],[0,1,0],[0,0,1]]]\n"
        "dwell = [0.1, 0.2]\nperiodic = true\ndelay = 0.05\nleader = [1, 0, 0]\n"
        '[leader_signal]\nx0 = ["2*cos(t) + 3*cos(2*t)"]\n'
        '[[agents]]\npreset = "scalar_linear"\nparams = {a = 2.0}\ninitial = [0.1]\n'
        '[[agents]]\npreset = "single_integrator"\ncount = 2\ninitial = [[0.2], [0.3]]\n'
        "[cost]\nQ = 1.0\nR = [0.25, 0.5, 1.0]\n"
    )
    js = tmp_path / "p.json"
    js.write_text(json.dumps(GOOD))
    for path in (toml, js):
        p = load_problem(path)
        assert p.n_agents == 3 and len(p.network) == 2 and p.network.periodic
        assert_allclose(p.network.dwell, [0.1, 0.2])
        assert_allclose(p.network.delay, 0.05 * (1 - np.eye(3)))
        assert_allclose(p.initial, [[0.1], [0.2], [0.3]])
        assert_allclose(p.pinning, [1, 0, 0])
        assert [a.name for a in p.agents] == [
            "scalar_linear",
            "single_integrator",
            "single_integrator",
        ]
        assert p.agents[0].params == {"a": 2.0}
        assert p.cost is not None
        assert sorted(p.cost.link_weights) == [(0, 2), (1, 0)]
        assert_allclose([r[0, 0] for r in p.cost.input_weights], [0.25, 0.5, 1.0])
        assert p.leader_signal is not None and p.leader_signal[0].names == {"t"}


def test_edge_list_form_equals_matrix_form():
    edges = problem_from_dict({"network": {"agents": 3, "edges": [[[1, 0]], [[0, 2]]]}})
    dense = problem_from_dict({"network": {"matrices": GOOD["network"]["matrices"]}})
    for a, b in zip(edges.network.matrices, dense.network.matrices, strict=True):
        assert_array_equal(a.to_dense(), b.to_dense())


def test_custom_agent_and_policy_and_per_link_cost():
    p = problem_from_dict(
        {
            "network": {"matrices": [[[1, 1], [0, 1]]]},
            "agents": [
                {
                    "count": 2,
                    "state": ["x1", "x2"],
                    "input": ["u"],
                    "f": ["-x1 + x2", "-0.5*x1 - 0.5*x2*(1 - (cos(2*x1) + 2)**2)"],
                    "g": [["0"], ["cos(2*x1) + 2"]],
                    "policy": ["-3*x2 + (x1 - x1[1])"],
                    "initial": [1.0, -1.0],
                }
            ],
            "cost": {"Q": {"0,1": [[2.0, 0.0], [0.0, 1.0]]}, "R": [[0.5]]},
        }
    )
    assert p.policies[0] is not None and p.policies[0][0].indexed == {("x1", 1)}
    assert_allclose(p.cost.link_weights[(0, 1)], np.diag([2.0, 1.0]))


def bad(data_patch):
    """GOOD with one key replaced: path 'a.b' -> value (None deletes)."""
    data = json.loads(json.dumps(GOOD))
    for dotted, value in data_patch.items():
        node = data
        parts = dotted.split(".")
        for part in parts[:-1]:
            node = node[int(part)] if isinstance(node, list) else node[part]
        last = parts[-1]
        if isinstance(node, list):
            node[int(last)] = value
        elif value is None:
            del node[last]
        else:
            node[last] = value
    return data


# (patch, the key the message must name, a fragment of what was expected)
BAD_INPUTS = [
    (
        {"network.matrices": [[[1, 2, 0], [1, 1, 0], [0, 0, 1]]]},
        "network.matrices[0][0][1]",
        "0 or 1",
    ),
    (
        {"network.matrices": [[[1, 0, 0], [1, 0, 0], [0, 0, 1]]]},
        "network.matrices[0][1][1]",
        "s_ii = 1",
    ),
    (
        {"network.matrices": [[[1, 0, 0], [1, 1, 0]]]},
        "network.matrices[0][0]",
        "expected 2 entries (a square matrix: 2 rows, so 2 entries in each), got 3",
    ),
    (
        {"network.matrices": [[[1, 0, 0], [1, 1], [0, 0, 1]]]},  # ragged: the row is named
        "network.matrices[0][1]",
        "expected 3 entries (a square matrix: 3 rows, so 3 entries in each), got 2",
    ),
    (
        {"network.matrices": [[[1, 0, 0], [1, 1, 0], [0, 0, 1]], [[1, 0], [0, 1]]]},
        "network.matrices[1]",
        "expected 3 rows (every matrix is 3 x 3: the network's first matrix sets N = 3 agents)",
    ),
    (
        {"network.matrices": [[[1, float("nan"), 0], [1, 1, 0], [0, 0, 1]]]},
        "network.matrices[0][0][1]",
        "finite",
    ),
    ({"network.matrices": "eye(3)"}, "network.matrices", "list"),
    ({"network.dwell": -0.1}, "network.dwell", "> 0"),
    ({"network.dwell": [0.1, float("nan")]}, "network.dwell[1]", "finite"),
    ({"network.dwell": [0.1]}, "network.dwell", "list of 2"),
    ({"network.delay": -1.0}, "network.delay", ">= 0"),
    ({"network.delay": [[0, -0.1, 0], [0, 0, 0], [0, 0, 0]]}, "network.delay[0][1]", ">= 0"),
    ({"network.t0": -2.0}, "network.t0", ">= 0"),
    ({"network.periodic": "yes"}, "network.periodic", "true or false"),
    ({"network.leader": [1, -1, 0]}, "network.leader[1]", ">= 0"),
    ({"network.leader": [1, 0]}, "network.leader", "list of 3"),
    ({"network.window": 0}, "network.window", "integer >= 1"),
    ({"network.colour": 1}, "network.colour", "unknown key"),
    ({"network.periodc": True}, "network.periodc", "unknown key (did you mean 'periodic'?"),
    ({"agents.0.prest": "x"}, "agents[0].prest", "did you mean 'preset'?"),
    ({"extra": 1}, "extra", "unknown key"),
    ({"network": None}, "network", "missing"),
    ({"agents.0.preset": "rocket"}, "agents[0].preset", "expected one of"),
    ({"agents.0.initial": [0.1, 0.2]}, "agents[0].initial", "list of 1"),
    ({"agents.0.count": 3}, "agents[1].count", "5 agents so far, more than the 3 of the network"),
    ({"agents.0.params": {"a": "two"}}, "agents[0].params.a", "number"),
    ({"agents.0.speed": 3}, "agents[0].speed", "unknown key"),
    (
        {"leader_signal.x0": ["__import__('os').system('echo pwned')"]},
        "leader_signal.x0[0]",
        "__import__",
    ),
    ({"leader_signal.x0": ["t.real"]}, "leader_signal.x0[0]", "Attribute"),
    ({"leader_signal.x0": ["(lambda: t)()"]}, "leader_signal.x0[0]", "lambda"),
    ({"leader_signal.x0": ["x + 1"]}, "leader_signal.x0[0]", "unknown name"),
    ({"cost.R": -1.0}, "cost.R", "positive definite"),
    ({"cost.Q": [[1.0, 2.0], [0.0, 1.0]]}, "cost.Q", "list of 1"),
    ({"cost.Q": {"0,1": 1.0}}, "cost.Q.0,1", "never receives"),
    ({"cost.Q": {"1,0": 1.0}}, "cost.Q", "no weight for link"),
]


@pytest.mark.parametrize(("patch", "key", "fragment"), BAD_INPUTS)
def test_bad_input_names_the_key(patch, key, fragment):
    with pytest.raises(SpecError) as info:
        problem_from_dict(bad(patch), source="bad.toml")
    message = str(info.value)
    assert info.value.key == key, message
    assert message.startswith(f"bad.toml: {key}: "), message
    assert fragment in message, message
    assert "\n" not in message


def test_custom_model_errors_name_the_key():
    data = {
        "network": {"matrices": [[[1]]]},
        "agents": [{"state": ["x"], "input": ["u"], "f": ["x.__class__"], "g": [["1"]]}],
    }
    with pytest.raises(SpecError) as info:
        problem_from_dict(data, source="m.json")
    assert info.value.key == "agents[0].f[0]"
    data["agents"][0]["f"] = ["x", "x"]
    with pytest.raises(SpecError, match=r"agents\[0\]\.f"):
        problem_from_dict(data)


def test_malformed_files(tmp_path):
    broken = tmp_path / "broken.toml"
    broken.write_text("[network\nmatrices = 1\n")
    with pytest.raises(SpecError, match="not valid TOML"):
        load_problem(broken)
    broken_json = tmp_path / "broken.json"
    broken_json.write_text('{"network": ')
    with pytest.raises(SpecError, match="not valid JSON"):
        load_problem(broken_json)
    other = tmp_path / "problem.yaml"
    other.write_text("network: {}")
    with pytest.raises(SpecError, match=r"\.toml or \.json"):
        load_problem(other)
    with pytest.raises(SpecError, match="cannot read"):
        load_problem(tmp_path / "missing.toml")


def test_toml_nan_and_inf_are_rejected(tmp_path):
    f = tmp_path / "nan.toml"
    f.write_text("[network]\nmatrices = [[[1]]]\ndwell = nan\n")
    with pytest.raises(SpecError, match=r"network\.dwell: expected a finite number"):
        load_problem(f)
    f.write_text("[network]\nmatrices = [[[1]]]\ndelay = inf\n")
    with pytest.raises(SpecError, match=r"network\.delay: expected a finite number"):
        load_problem(f)


def test_every_schema_key_is_documented():
    from pathlib import Path

    doc = (Path(__file__).parents[1] / "docs" / "problem-files.md").read_text()
    for table, keys in [*SCHEMA.items(), *GAME_SCHEMA.items()]:
        for key in keys:
            spelled = (f"`[{key}]`", f"`[[{key}]]`") if table == "" else (f"`{key}`",)
            assert any(s in doc for s in spelled), f"{table}.{key} is not documented"
