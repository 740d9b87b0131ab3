"""Benchmark: the event-driven simulator against the fixed-step one at equal accuracy.

Report Example 1 (sequence (5), dwell 0.1 s, x(0) = (0.01, -0.01, 0.1)) with Theorem 1 gains
over 3 s.  The fixed-step (Euler) step is halved until its largest error against the exact
event-driven trajectory (on a 1 ms grid) is below the target; both runs are then timed.

    python benchmarks/simulate.py [--target 1e-4]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from optcoord.consensus.gains import GainSettings, GainSynthesizer
from optcoord.consensus.simulation import simulate_event_driven, simulate_fixed_step
from optcoord.model.network import SwitchingSequence

S5 = [
    [[1, 0, 0], [1, 1, 0], [0, 0, 1]],
    [[1, 0, 1], [0, 1, 0], [0, 0, 1]],
    [[1, 0, 0], [0, 1, 0], [0, 1, 1]],
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", type=float, default=1e-4)
    parser.add_argument("--objective", default="standard")
    args = parser.parse_args()
    seq = SwitchingSequence(S5, 0.1, periodic=True)
    x0, horizon = [0.01, -0.01, 0.1], 3.0
    rule = lambda: GainSynthesizer(seq, settings=GainSettings(objective=args.objective))  # noqa: E731
    start = time.perf_counter()
    exact = simulate_event_driven(seq, x0, rule(), horizon=horizon)
    t_event = time.perf_counter() - start
    grid = np.linspace(0, horizon, 3001)
    step, error = 0.01, np.inf
    while error > args.target and step > 1e-7:
        step /= 2
        start = time.perf_counter()
        approx = simulate_fixed_step(seq, x0, rule(), horizon=horizon, step=step)
        t_fixed = time.perf_counter() - start
        error = float(np.abs(approx.at(grid) - exact.at(grid)).max())
    print(f"Example 1, objective {args.objective}, {horizon:g} s, target accuracy {args.target:g}")
    print(f"event-driven: {exact.events} events, {1e3 * t_event:8.1f} ms (exact)")
    print(f"fixed step h = {step:.3g}: error {error:.2e}, {1e3 * t_fixed:8.1f} ms")
    print(f"ratio fixed-step / event-driven: {t_fixed / t_event:.1f}x")


if __name__ == "__main__":
    main()
