"""The job behind ``optcoord pi``: policy iteration from the model (:mod:`optcoord.jobs.pi`) or
learning from a record (:mod:`optcoord.jobs.learn`), one contract
(:mod:`optcoord.jobs.contract`) over both; a module of its own so that neither of the two
imports the other."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from optcoord.io.pi_json import write_pi_json
from optcoord.jobs.contract import Outcome, following, iteration_bar
from optcoord.jobs.families import PIPlan, ProblemFile, family
from optcoord.jobs.learn import learn, learning_settings
from optcoord.jobs.pi import prepare_pi, run_pi, write_pi
from optcoord.optimal.from_data.off_policy import noise_disagreement
from optcoord.optimal.model_based.pi_settings import PISettings

__all__ = ["PIJob"]


@dataclass(frozen=True)
class _PIJobPlan:
    problem: ProblemFile
    options: Mapping[str, Any]
    prepared: PIPlan | None  # from the model (None with ``data``)
    learning: Any  # the learning settings, with ``data``


def _interval_bar(bar: Any) -> Callable[[int, float], None]:
    """An ``on_interval(steps, estimate)`` that moves a progress bar."""

    def moved(steps: int, estimate: float) -> None:
        bar.update(1)
        bar.set_postfix_str(f"interval {steps}: error estimate {estimate:.2g}", refresh=False)

    return moved


def _fits_bar(bar: Any) -> Callable[[int, float], None]:
    """An ``on_fit(done, total)`` that moves a progress bar over the identifications and the
    reruns that propagate their uncertainty."""

    def moved(done: int, total: float) -> None:
        bar.total = total
        bar.update(done - bar.n)

    return moved


SHOWN_TERMS = 8
"""Terms of a learned value printed per agent (pi.json holds every weight and term)."""


def weighted_value(i: int, theta: np.ndarray, terms: list[str] | None) -> str:
    """Agent ``i``'s learned value as the weights times the basis terms they weigh
    (``V_0 = 0.3236*((x0_0 - x1_0)**2) + ...``); the weights alone when the terms are not
    known.  At most :data:`SHOWN_TERMS` terms, then how many more."""
    if terms is None or len(terms) != len(theta):
        return f"theta = {np.array2string(theta, precision=6)}"
    shown = " + ".join(f"{w:.6g}*({t})" for w, t in zip(theta[:SHOWN_TERMS], terms, strict=False))
    more = len(theta) - SHOWN_TERMS
    rest = f" + ... ({more} more terms in pi.json)" if more > 0 else ""
    return f"V_{i} = {shown}{rest}".replace("+ -", "- ")


class PIJob:
    """``pi``: policy iteration from the model (options ``method``, ``basis``), or learning
    from a record (``data``, with ``quadrature``, ``interval``, ``tolerance``, ``algorithm``,
    ``gamma``, and ``mapping`` for a robot log);
    ``holds`` is the result's ``success``."""

    name = "pi"
    writes = True

    def prepare(self, problem: ProblemFile, options: Mapping[str, Any]) -> _PIJobPlan:
        basis = options.get("basis", "quadratic")
        if options.get("data") is not None:
            return _PIJobPlan(problem, options, None, learning_settings(problem, options))
        return _PIJobPlan(
            problem,
            options,
            prepare_pi(problem, basis=basis, information=options.get("information", "neighbours")),
            None,
        )

    def run(self, plan: _PIJobPlan, *, show_progress: bool = False) -> Outcome:
        o, problem = plan.options, plan.problem
        basis, method = o.get("basis", "quadratic"), o.get("method", "model")
        facts: dict[str, Any] = {"players": family(problem).players, "method": method}
        result: Any
        if plan.learning is not None:
            algorithm = o.get("algorithm", "off-policy")
            identifying = algorithm == "output-error"
            unit = "fit" if identifying else "interval"
            with following(show_progress, "learning from the record", unit) as bar:
                moved = None if bar is None else (_fits_bar if identifying else _interval_bar)(bar)
                result, origin, document = learn(
                    problem,
                    o["data"],
                    mapping=o.get("mapping"),
                    basis=basis,
                    settings=plan.learning,
                    algorithm=algorithm,
                    gamma=o.get("gamma", 0.98),
                    on_interval=moved,
                    information=o.get("information", "neighbours"),
                )
            facts |= {
                "document": document,
                # the record was made by whatever policy its maker used; the policy named here
                # is the first one the learning evaluates
                "origin": f"learned {algorithm} from {o['data']}; "
                "first evaluated (not the record's) ",
            }
        else:
            budget = PISettings(method=method).max_iterations  # the bar's end, at most
            with following(show_progress, "policy iteration", "iteration", total=budget) as bar:
                result, origin = run_pi(
                    problem,
                    method=method,
                    basis=basis,
                    on_iteration=None if bar is None else iteration_bar(bar),
                    plan=plan.prepared,
                )
            facts["origin"] = "initial "
        facts["policy"] = origin
        return Outcome.of(self.name, result, holds=bool(result.success), facts=facts)

    def write(self, outcome: Outcome, directory: str | Path) -> str:
        f = outcome.facts
        if "document" in f:
            write_pi_json(directory, f["document"])
        else:
            write_pi(
                directory,
                outcome.result,
                method=f["method"],
                origin=f["policy"],
                players=f["players"],
            )
        return f"wrote {directory}/pi.json"

    def summary(self, outcome: Outcome) -> dict[str, Any]:
        return {
            "status": outcome.status,
            "holds": outcome.holds,
            "message": outcome.message,
            "verdicts": {"pi": {"status": outcome.status, "message": outcome.message}},
        }

    def lines(self, outcome: Outcome, *, as_json: bool = False) -> list[str]:
        f, result = outcome.facts, outcome.result
        out = [f"{result.status.upper()}: {result.message}", f"{f['origin']}policy: {f['policy']}"]
        who = "player" if f["players"] else "agent"
        bases = getattr(result, "bases", ()) or ()
        for i, theta in enumerate(result.theta):
            terms = bases[i].strings() if i < len(bases) else None
            out.append(f"  {who} {i}: {weighted_value(i, theta, terms)}")
        fits = dict.fromkeys(fit.message for fit in getattr(result, "fits", ()))
        out.extend(f"  identified {message}" for message in fits)
        noise = getattr(result, "noise", None) or {}
        if warning := noise_disagreement(noise):
            out.append(f"  warning: {warning}")
        if noise.get("noisy"):
            sigma = noise["sigma"]
            tried = ", ".join(
                f"{c['interval']} ({c['error_estimate']:.2g})" for c in noise["candidates"]
            )
            out.append(
                f"  noise: sigma {min(sigma):.3g}..{max(sigma):.3g} ({noise['source']}); smoothed "
                f"over {noise['window']} samples; interval {result.interval} of {tried} (steps "
                "and estimated relative errors)"
            )
        return out
