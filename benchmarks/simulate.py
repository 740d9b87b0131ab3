"""Benchmark: the event-driven simulator against the fixed-step one at equal accuracy.

Two closed loops under the standard gains (11), the case where agents slide and a fixed step
chatters:

* report Example 1: sequence (5), dwell 0.1 s, x(0) = (0.01, -0.01, 0.1), 3 s;
* a 200-agent network switching among 5 random matrices (2% density), dwell 0.1 s, 1 s.

The **named baseline** is explicit Euler (``simulate_fixed_step``): its step is halved until its
largest error against the exact event-driven trajectory (on a 1 ms grid) is below the target;
then both are timed (the best of 20 event-driven runs, of 3 fixed-step runs).  Prints the
events, the cost per event and the ratio (no target: the floor below bounds it).

Also printed, as the **floor** both sides pay: the same closed loop with an interval that does
nothing (the gain synthesis at every switching instant, the held links, the trajectory), timed
in turn with the event-driven runs (the best of 20 of each).  No simulator of this loop beats
the fixed step by more than ``fixed / floor``.

    python benchmarks/simulate.py [--target 1e-4] [--quick]
"""

from __future__ import annotations

import argparse
import time
import tomllib
from collections.abc import Callable

import numpy as np

from optcoord.consensus import simulation
from optcoord.consensus.gains import GainSettings, GainSynthesizer
from optcoord.consensus.simulation import simulate_event_driven, simulate_fixed_step
from optcoord.consensus.trajectory import Trajectory
from optcoord.io.examples import example_path
from optcoord.model.network import SwitchingSequence

S5 = tomllib.loads(example_path("report_sequence_5.toml").read_text())["network"]["matrices"]
"""The report's sequence (5), from the shipped example."""


def best_of(repeats: int, *runs: Callable[[], Trajectory]) -> tuple[list[float], Trajectory]:
    """The least time of each run over ``repeats`` rounds, the runs taken in turn within a
    round (so that a change in the machine's load falls on all of them alike), and the first
    run's output."""
    best, out = [np.inf] * len(runs), None
    for _ in range(repeats):
        for i, run in enumerate(runs):
            start = time.perf_counter()
            result = run()
            best[i] = min(best[i], time.perf_counter() - start)
            out = result if i == 0 else out
    assert out is not None
    return best, out


def compare(
    name: str, seq: SwitchingSequence, x0: np.ndarray, horizon: float, target: float
) -> None:
    def rule() -> GainSynthesizer:
        return GainSynthesizer(seq, settings=GainSettings(objective="standard"))

    def idle(hists: object, x: np.ndarray, *args: object) -> tuple[np.ndarray, int]:
        return x, 1  # an interval that does nothing: what is left is common to both sides

    (t_event, t_floor), exact = best_of(
        20,
        lambda: simulate_event_driven(seq, x0, rule(), horizon=horizon),
        lambda: simulation._closed_loop(seq, x0, rule(), horizon, None, idle, 10**12, "floor"),
    )
    grid = np.linspace(0, horizon, round(horizon * 1000) + 1)
    reference = exact.at(grid)
    step, error = 0.01, np.inf
    while error > target and step > 1e-7:
        step /= 2
        approx = simulate_fixed_step(seq, x0, rule(), horizon=horizon, step=step)
        error = float(np.abs(approx.at(grid) - reference).max())
    (t_fixed,), _ = best_of(
        3, lambda: simulate_fixed_step(seq, x0, rule(), horizon=horizon, step=step)
    )
    print(f"{name}: {horizon:g} s, standard gains, target accuracy {target:g}")
    print(
        f"  event-driven (exact): {exact.events:6d} events {1e3 * t_event:9.1f} ms, "
        f"{1e6 * t_event / exact.events:7.1f} us per event"
    )
    print(f"  fixed step h = {step:.3g}: error {error:.2e}, {1e3 * t_fixed:9.1f} ms  (baseline)")
    print(
        f"  floor (gains at {exact.switch_times.size} instants, links, trajectory): "
        f"{1e3 * t_floor:.2f} ms; fixed / floor {t_fixed / t_floor:.0f}x bounds any ratio"
    )
    print(f"  ratio fixed-step / event-driven: {t_fixed / t_event:.1f}x")
    print(f"  event-driven / floor: {t_event / t_floor:.2f}x (target <= 3 at 200 agents)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", type=float, default=1e-4)
    parser.add_argument("--quick", action="store_true", help="the 200-agent run over 0.3 s")
    args = parser.parse_args()
    compare(
        "Example 1",
        SwitchingSequence(S5, 0.1, periodic=True),
        np.array([0.01, -0.01, 0.1]),
        3.0,
        args.target,
    )
    rng = np.random.default_rng(0)
    n = 200
    mats = []
    for _ in range(5):
        m = (rng.random((n, n)) < 0.02).astype(int)
        np.fill_diagonal(m, 1)
        mats.append(m)
    compare(
        f"{n} agents, 5 matrices",
        SwitchingSequence(mats, 0.1, periodic=True),
        rng.normal(size=n),
        0.3 if args.quick else 1.0,
        args.target,
    )


if __name__ == "__main__":
    main()
