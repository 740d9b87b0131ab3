"""Checks of a run on the Robotarium's simulator (``rps``): what its own report says, and how
close the robots came to a reference.

The simulator ends a script with ``call_at_scripts_end()``, which prints the estimated real
time and, for each kind of error it counted, "Simulation had N iteration(s) where ...": the
actuator limits exceeded, robots that collided, robots outside the boundaries.
"""

from __future__ import annotations

import re

from verify.inputs import InvalidInput
from verify.verdict import Verdict

__all__ = ["check_close_to", "check_testbed_report", "read_testbed_report"]

_SECONDS = re.compile(r"take approximately (\d+) real seconds")
_ERRORS = {
    "actuator": re.compile(r"had (\d+) iteration\(s\) where the actuator limits were exceeded"),
    "collision": re.compile(r"had (\d+) iteration\(s\) where robots collided"),
    "boundary": re.compile(r"had (\d+) iteration\(s\) robots were outside the boundaries"),
}


def read_testbed_report(text: str) -> dict[str, int]:
    """The estimated real seconds and the error counts (0 when not reported) of the
    simulator's output.

    Examples
    --------
    >>> read_testbed_report("Your simulation will take approximately 30 real seconds when ...")
    {'seconds': 30, 'actuator': 0, 'collision': 0, 'boundary': 0}
    """
    found = _SECONDS.search(text)
    if found is None:
        raise InvalidInput("the simulator's output has no report (no call_at_scripts_end?)")
    out = {"seconds": int(found.group(1))}
    for name, pattern in _ERRORS.items():
        hit = pattern.search(text)
        out[name] = int(hit.group(1)) if hit else 0
    return out


def check_testbed_report(text: str) -> Verdict:
    """The simulator counted no iteration over the actuator limits, no collision and no robot
    outside the arena; the witness has the estimated real time."""
    report = read_testbed_report(text)
    errors = {k: v for k, v in report.items() if k != "seconds" and v}
    holds = not errors
    what = ", ".join(f"{v} {k}" for k, v in errors.items())
    message = (
        f"no actuator, collision or boundary errors; about {report['seconds']} s on the testbed"
        if holds
        else f"the simulator counted iterations with errors: {what}"
    )
    return Verdict(
        "testbed limits",
        holds,
        0.0 if holds else -float(sum(errors.values())),
        0.0,
        report if holds else None,
        None if holds else report,
        message,
    )


def check_close_to(
    name: str, value: float, reference: float, *, atol: float = 0.0, rtol: float = 0.0
) -> Verdict:
    """``|value - reference| <= atol + rtol |reference|``."""
    allowed = atol + rtol * abs(reference)
    if not allowed > 0:
        raise InvalidInput("atol or rtol: expected a tolerance > 0")
    gap = abs(value - reference)
    holds = gap <= allowed
    facts = {"value": value, "reference": reference, "difference": gap}
    return Verdict(
        name,
        holds,
        allowed - gap,
        allowed,
        facts if holds else None,
        None if holds else facts,
        f"{value:.6g} against {reference:.6g}: off by {gap:.3g} ({'within' if holds else 'beyond'} "
        f"{allowed:.3g})",
    )
