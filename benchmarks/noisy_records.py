"""Benchmark: learning from noisy records, the noise-robust estimator against plain least squares.

The recorded-data study's 3-state agent (unstable eigenvalue 2.18, state RMS 0.057 under
probing), recorded by scipy every 2 ms in 4 s, 16 s and 4 x 16 s, with Gaussian noise of
standard deviation 0, 1e-3 and 1e-2 on the states; learned by the default estimator (noise
estimated from the record, smoothing, corrections, interval chosen from the data) and by the
named baseline, plain least squares on the same record (``state_noise=0``), and by policy
iteration on the agent identified by output-error maximum likelihood (``--algorithm
output-error``).  Prints per cell the three relative errors against python-control's ``care``,
their statuses and error estimates, the time ratio of the default to the baseline, and the
cells where ``converged`` came with an error above the tolerance (there must be none); then
the Cramer-Rao bound of an estimator that knows the model's form and sees 1, 2 or 4 s at a
time (``studies.noise_floor``), against which the errors read.

    python benchmarks/noisy_records.py
"""

from __future__ import annotations

from studies.noise_floor import bound_table
from studies.recorded_data import three_state_table

TOLERANCE = 1e-3


def main() -> None:
    rows = three_state_table([0.0, 1e-3, 1e-2], [(1, 4.0), (1, 16.0), (4, 16.0)])
    print(
        f"{'data':>6} {'sigma':>7} | {'new: error':>11} {'estimate':>9} {'status':<22} {'S':>4}"
        f" | {'plain: error':>12} {'status':<22} | {'output-error':>12} {'estimate':>9} "
        f"{'status':<22} {'s':>5} | time ratio"
    )
    false = 0
    for row in rows:
        new, plain, found = row["new"], row["plain"], row["identified"]
        for cell in (new, plain, found):
            false += cell["status"] == "converged" and cell["relative_error"] > TOLERANCE
        ratio = new["seconds"] / max(plain["seconds"], 1e-9)
        print(
            f"{row['seconds']:>5.0f}s {row['sigma']:>7.0e} | {new['relative_error']:>11.2e} "
            f"{new['error_estimate']:>9.2e} {new['status']:<22} {new['interval']:>4} | "
            f"{plain['relative_error']:>12.2e} {plain['status']:<22} | "
            f"{found['relative_error']:>12.2e} {found['error_estimate']:>9.2e} "
            f"{found['status']:<22} {found['seconds']:>5.1f} | {ratio:>6.1f}x"
        )
    print(f"converged with an error above {TOLERANCE:g}: {false} of {3 * len(rows)} runs")
    print("Cramer-Rao bound on 4 x 16 s (median of the largest relative weight error):")
    for bound in bound_table():
        segment, sigma = bound["segment"], bound["sigma"]
        print(f"  segments of {segment:g} s, sigma {sigma:g}: {bound['median']:.2e}")


if __name__ == "__main__":
    main()
