"""The result of every checker: :class:`Verdict`."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Verdict", "no_rise", "to_jsonable"]


def to_jsonable(value: Any, *, null_non_finite: bool = False) -> Any:
    """Convert numpy scalars/arrays, tuples and nested mappings to JSON-safe Python values.

    Non-finite floats become the strings ``"inf"``, ``"-inf"`` and ``"nan"`` so that the output
    is strict JSON - or, with ``null_non_finite``, ``None`` (a number that could not be
    computed, such as a failed solve's cost).
    """
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v, null_non_finite=null_non_finite) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist(), null_non_finite=null_non_finite)
    if isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
        return [to_jsonable(v, null_non_finite=null_non_finite) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        if math.isfinite(f):
            return f
        return None if null_non_finite else str(f)
    if value is None or isinstance(value, str):
        return value
    raise TypeError(f"cannot convert {type(value).__name__} to JSON")


@dataclass(frozen=True)
class Verdict:
    """Whether a condition holds, by how much, and the evidence.

    Attributes
    ----------
    condition : str
        Name of the condition checked, e.g. ``"sequential completeness"``.
    holds : bool
        True when the condition holds.
    margin : float or None
        How far inside the condition, in its own units; negative when violated.  Always a
        finite number, or None when there is no number to give (nothing was checked, a
        reference failed), and then ``no_margin`` says why.
    tolerance : float
        The tolerance the decision used (0 for exact, structural conditions).
    witness : mapping or None
        What proves the condition when it holds.
    counterexample : mapping or None
        Where the condition first fails when it does not hold.
    message : str
        One sentence for a person.
    no_margin : str
        Why ``margin`` is None (empty when there is a margin).

    Raises
    ------
    ValueError
        When ``margin`` is NaN or infinite, when it is None without ``no_margin``, when a
        violated verdict has a positive margin, or when a holding verdict has a margin below
        ``-tolerance``.
    """

    condition: str
    holds: bool
    margin: float | None
    tolerance: float
    witness: Mapping[str, Any] | None
    counterexample: Mapping[str, Any] | None
    message: str
    no_margin: str = ""

    def __post_init__(self) -> None:
        if self.margin is None:
            if not self.no_margin:
                raise ValueError(f"{self.condition}: a verdict without a margin must say why")
            return
        if not math.isfinite(self.margin):
            raise ValueError(f"{self.condition}: margin must be finite, got {self.margin}")
        if not self.holds and self.margin > 0:
            raise ValueError(f"{self.condition}: violated with a positive margin {self.margin}")
        if self.holds and self.margin < -abs(self.tolerance):
            raise ValueError(
                f"{self.condition}: holds with margin {self.margin} below -tolerance "
                f"{self.tolerance}"
            )

    def __bool__(self) -> bool:
        return self.holds

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dictionary with the keys of the fields (``holds`` among them).

        Entries of the counterexample that say where the condition first fails (keys starting
        with ``first_``, such as ``first_failing_window``) are repeated at the top level, so a
        script can read ``d["first_failing_window"]`` without knowing the checker.
        """
        firsts = {k: v for k, v in (self.counterexample or {}).items() if k.startswith("first_")}
        result: dict[str, Any] = to_jsonable(
            {
                **firsts,
                "condition": self.condition,
                "holds": self.holds,
                "margin": self.margin,
                "no_margin": self.no_margin or None,
                "tolerance": self.tolerance,
                "witness": self.witness,
                "counterexample": self.counterexample,
                "message": self.message,
            }
        )
        return result


def no_rise(
    name: str,
    t: Any,
    values: Any,
    tol: float,
    *,
    noun: str = "",
    witness: dict[str, Any] | None = None,
    held: str = "",
) -> Verdict:
    """Whether a sampled function of time (``values`` at the times ``t``) never rises by more
    than ``tol`` between two samples; the first rise is the counterexample (its time and
    size), ``held`` the message when it never rises (``noun`` names the function in the
    message of a rise)."""
    ts, v = np.asarray(t, dtype=np.float64), np.asarray(values, dtype=np.float64)
    rise = np.diff(v)
    worst = float(rise.max(initial=-np.inf))
    if worst > tol:
        k = int(np.argmax(rise > tol))
        return Verdict(
            name,
            False,
            -worst,
            tol,
            None,
            {"first_time": float(ts[k + 1]), "rise": float(rise[k])},
            f"{noun + ' ' if noun else ''}rose by {rise[k]:.3g} at t = {ts[k + 1]:g}",
        )
    margin = -worst if np.isfinite(worst) else 0.0  # one sample: nothing could rise
    return Verdict(name, True, margin, tol, witness or {"samples": int(v.size)}, None, held)
