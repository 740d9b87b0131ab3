"""The Robotarium simulator (rps) for the tests: required in CI (OPTCOORD_REQUIRE_ROBOTARIUM,
set by .ci/run), skipped with the reason elsewhere when it is missing."""

import importlib.util
import os

import pytest


def require_rps() -> None:
    """Fail (in CI) or skip (elsewhere) when rps and cvxopt are not importable."""
    missing = [m for m in ("rps", "cvxopt") if importlib.util.find_spec(m) is None]
    if not missing:
        return
    why = f"{' and '.join(missing)} not installed (pip install 'optcoord[robotarium]')"
    if os.environ.get("OPTCOORD_REQUIRE_ROBOTARIUM"):
        pytest.fail(why)
    pytest.skip(why)
