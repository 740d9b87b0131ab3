"""optcoord.results: the shape every result shares, and its families' statuses."""

import importlib
import pkgutil

import numpy as np
import pytest

import optcoord
from optcoord.results import Result


def result_classes() -> list[type]:
    """Every subclass of Result defined in optcoord (its modules imported)."""
    for info in pkgutil.walk_packages(optcoord.__path__, "optcoord."):
        if info.name.rpartition(".")[2] not in {"__main__", "launcher"}:
            importlib.import_module(info.name)
    found, todo = [], [Result]
    while todo:
        for sub in todo.pop().__subclasses__():
            found.append(sub)
            todo.append(sub)
    return found


def test_the_result_families_share_the_base():
    names = {c.__name__ for c in result_classes()}
    expected = {"GainResult", "Trajectory", "PIResult", "OffPolicyResult", "OnPolicyResult"}
    expected |= {"QResult", "QRecordResult", "BestResponseResult", "JointCost", "NashResult"}
    expected |= {"RiccatiResult", "DeploymentResult", "ChainedDeploymentResult", "Outcome"}
    expected |= {"FormationRun", "ChainedFormationRun", "AdaptiveRun"}
    assert expected <= names


def test_a_status_outside_the_family_is_refused():
    from optcoord.optimal.model_based.policy_iteration import PIResult

    with pytest.raises(ValueError, match="'convergd' is not one of converged"):
        PIResult("convergd", True, "", (), 0, (), ())
    with pytest.raises(ValueError, match="success=True disagrees with status 'max_iterations'"):
        PIResult("max_iterations", True, "", (), 0, (), ())
    ok = PIResult("converged", True, "done", (), 1, (), ())
    assert (ok.status, ok.success, ok.message, dict(ok.verdicts)) == ("converged", True, "done", {})


def test_a_gain_result_on_links_builds_the_matrix_it_holds():
    from optcoord.consensus.gain_result import GainResult

    rows, cols = np.array([0, 1, 1]), np.array([1, 0, 2])
    indptr = np.array([0, 1, 3, 3])
    values = np.array([0.5, 0.25, 2.0])
    zeros = np.zeros(3)
    result = GainResult.on_links(
        values,
        3,
        (rows, cols, indptr),
        status="optimal",
        success=True,
        message="",
        instant=0,
        time=0.0,
        bound=zeros,
        budget=zeros,
        cases=np.zeros((3, 1), np.int8),
    )
    dense = np.zeros((3, 3))
    dense[rows, cols] = values
    np.testing.assert_array_equal(result.alpha.toarray(), dense)
    held = result.with_matrix(dense)
    assert held.links() is None and held.alpha is dense
    assert result.links()[2] is values
    with pytest.raises(ValueError, match="disagrees"):
        GainResult("infeasible", True, "", 0, 0.0, dense, zeros, zeros, np.zeros((3, 1), np.int8))
