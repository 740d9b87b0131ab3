"""The packages' public names are what ``__all__`` says, whatever was imported before.

``optcoord.optimal.policy_iteration`` is a function and was the name of its module: importing
the module must not hide the function (it did: ``from optcoord.optimal import policy_iteration``
gave the module)."""

import importlib
import subprocess
import sys
import types

import pytest

PACKAGES = [
    "optcoord", "optcoord.model", "optcoord.consensus", "optcoord.optimal", "optcoord.apps",
    "optcoord.io", "optcoord.jobs", "verify", "studies",
]  # fmt: skip


def test_a_function_named_like_its_module_stays_the_function_in_a_fresh_interpreter():
    code = (
        "import optcoord.optimal.from_data.qlearning, optcoord.optimal.model_based.admissibility\n"
        "import optcoord.optimal.model_based.policy_iteration\n"
        "from optcoord.optimal import policy_iteration, admissibility\n"
        "import optcoord.optimal as o, sys\n"
        "assert callable(policy_iteration) and callable(admissibility)\n"
        "assert o.policy_iteration is sys.modules['optcoord.optimal.model_based.policy_iteration']"
        ".policy_iteration\n"
        "from optcoord.optimal.model_based.policy_iteration import PISettings\n"
        "print(policy_iteration.__module__, admissibility.__module__)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == [
        "optcoord.optimal.model_based.policy_iteration",
        "optcoord.optimal.model_based.admissibility",
    ]


@pytest.mark.parametrize("package", PACKAGES)
def test_no_public_name_of_a_package_is_a_module(package):
    module = importlib.import_module(package)
    for name in module.__all__:  # each access may import submodules: later names must hold
        value = getattr(module, name)
        assert not isinstance(value, types.ModuleType), f"{package}.{name} is a module"
