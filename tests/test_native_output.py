"""Native solver output stays off the terminal unless asked (optcoord.native_output)."""

import subprocess
import sys

SCRIPT = """
import os
from optcoord import native_output
print("before", flush=True)
with native_output.silenced():
    os.write(1, b"native stdout\\n")
    os.write(2, b"native stderr\\n")
print("after", flush=True)
"""


def run(env_value):
    env = {"PATH": "/usr/bin:/bin"}
    if env_value is not None:
        env["OPTCOORD_SOLVER_OUTPUT"] = env_value
    import os

    env["PYTHONPATH"] = os.pathsep.join(sys.path)
    return subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, check=True
    )


def test_native_writes_inside_the_block_are_dropped_and_the_streams_restored():
    done = run(None)
    assert done.stdout == "before\nafter\n"
    assert done.stderr == ""


def test_the_environment_variable_lets_solver_output_through():
    done = run("1")
    assert done.stdout == "before\nnative stdout\nafter\n"
    assert done.stderr == "native stderr\n"


def test_a_contact_milp_prints_nothing():
    # a group of six contacts pushed apart (it cannot move as one): past the enumeration to
    # HiGHS's MILP and the LP polish
    code = """
import numpy as np
from optcoord.consensus.contact_surface import Contact
from optcoord.consensus.contacts import contact_velocities
e = np.array([2.3, -1.2, 0.1, 0.4])
group = [Contact(0, 1, 0.5, 0.2), Contact(1, 2, 0.3, 0.4), Contact(2, 3, 0.1, 0.6),
         Contact(3, 0, 0.2, 0.2), Contact(0, 2, 0.4, 0.1), Contact(1, 3, 0.3, 0.3)]
print(np.round(contact_velocities(e, group), 12).tolist())
"""
    import os

    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": os.pathsep.join(sys.path)}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    assert done.stdout.count("\n") == 1 and done.stdout.startswith("[")
    assert done.stderr == ""
