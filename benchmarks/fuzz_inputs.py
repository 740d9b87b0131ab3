"""The long fuzz of problem-file input (issue 11): by default 100,000 cases, half structural and
half byte-wise mutations of every shipped example and documented snippet.

Each case is loaded and validated by each command (``tests/fuzz_cases.py``); the run counts
the cases refused with the project's own one-line errors, the cases accepted, and the
failures (any other exception), printing the first few failures with their seed and type.
The test suite runs the same generators at a fixed seed and a bounded budget.

    python benchmarks/fuzz_inputs.py [--cases 100000] [--seed 0]
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
import traceback
from pathlib import Path

from hypothesis import HealthCheck, given, seed, settings

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from fuzz_cases import bytewise, run_case, structural, to_text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    outcomes: collections.Counter[str] = collections.Counter()
    failures: list[str] = []
    half = args.cases // 2

    def record(suffix: str, content: bytes, name: str, kind: str) -> None:
        try:
            outcomes[f"{kind} {run_case(suffix, content)}"] += 1
        except Exception as exc:  # the failures this fuzz exists to find
            outcomes[f"{kind} FAILED"] += 1
            if len(failures) < 10:
                last = traceback.extract_tb(exc.__traceback__)[-1]
                failures.append(
                    f"{kind} from {name}: {type(exc).__name__}: {exc} "
                    f"({last.filename}:{last.lineno})"
                )
        done = sum(outcomes.values())
        if done % 5000 == 0:
            print(f"  {done} cases, {outcomes[kind + ' FAILED']} {kind} failures", flush=True)

    budget = settings(
        max_examples=half,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )

    @seed(args.seed)
    @budget
    @given(structural())
    def structural_cases(case: tuple[str, object]) -> None:
        record(*to_text(case[1]), case[0], "structural")

    @seed(args.seed)
    @budget
    @given(bytewise())
    def bytewise_cases(case: tuple[str, bytes]) -> None:
        record(".toml", case[1], case[0], "byte-wise")

    start = time.perf_counter()
    structural_cases()
    bytewise_cases()
    elapsed = time.perf_counter() - start
    total = sum(outcomes.values())
    print(f"{total} cases in {elapsed:.0f} s:")
    for key in sorted(outcomes):
        print(f"  {key}: {outcomes[key]}")
    for line in failures:
        print(f"  {line}")
    failed = sum(v for k, v in outcomes.items() if k.endswith("FAILED"))
    print(f"failures: {failed}")
    raise SystemExit(1 if failed else 0)


if __name__ == "__main__":
    main()
