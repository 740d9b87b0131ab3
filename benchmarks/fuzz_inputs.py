"""The long fuzz of everything a user hands optcoord: by default 100,000 cases in six classes.

* ``structural`` and ``byte-wise``: mutations of every shipped example and documented snippet
  (``tests/fuzz_cases.py``), loaded and validated by each command;
* ``problem text``: text-level faults (BOM, CRLF, NUL, UTF-16, a table twice, datetimes,
  look-alike letters), ``record`` (NPZ and CSV), ``run directory`` and ``campaign`` (the file
  and a folder's ``campaign.json``), each read by its reader (``tests/fuzz_files.py``).

Each case runs under a 60 s alarm (past it, the case is counted as a hang and stopped).  The
closing lines give, per class, the cases refused with the project's own errors, accepted,
failed (any other exception), hung, and the slowest case; then the peak resident memory of the
whole process (every case ran in it, so no case used more).  The test suite runs the same
generators at a fixed seed and a bounded budget.

    python benchmarks/fuzz_inputs.py [--cases 100000] [--seed 0]
"""

from __future__ import annotations

import argparse
import collections
import resource
import signal
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import Any

from hypothesis import HealthCheck, given, seed, settings

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from fuzz_cases import bytewise, run_case, structural, to_text
from fuzz_files import FILE_KINDS, run_file_case

HANG_SECONDS = 60

SHARES = {
    "structural": 0.3,
    "byte-wise": 0.3,
    "problem text": 0.1,
    "record": 0.1,
    "run directory": 0.1,
    "campaign": 0.1,
}
"""Each class's share of the cases."""


class Hang(BaseException):
    """A case past ``HANG_SECONDS`` (a BaseException, so no ``except Exception`` keeps it)."""


def _alarm(number: int, frame: FrameType | None) -> None:
    raise Hang


def _runners() -> dict[str, tuple[Any, Callable[[Any], str]]]:
    """Class -> (strategy, run one case)."""
    out: dict[str, tuple[Any, Callable[[Any], str]]] = {
        "structural": (structural(), lambda case: run_case(*to_text(case[1]))),
        "byte-wise": (bytewise(), lambda case: run_case(".toml", case[1])),
    }
    for kind, strategy in FILE_KINDS.items():
        out[kind] = (strategy, lambda case, kind=kind: run_file_case(kind, case))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    counts: dict[str, collections.Counter[str]] = {k: collections.Counter() for k in SHARES}
    slowest: dict[str, float] = dict.fromkeys(SHARES, 0.0)
    failures: list[str] = []
    signal.signal(signal.SIGALRM, _alarm)
    start = time.perf_counter()
    for kind, (strategy, one) in _runners().items():
        _run_class(kind, strategy, one, args, counts, slowest, failures, start)
    elapsed = time.perf_counter() - start
    _report(counts, slowest, failures, elapsed)


def _run_class(  # Long on purpose: one class's cases, each timed, bounded and tallied
    kind: str,
    strategy: Any,
    one: Callable[[Any], str],
    args: argparse.Namespace,
    counts: dict[str, collections.Counter[str]],
    slowest: dict[str, float],
    failures: list[str],
    start: float,
) -> None:

    def record(case: Any) -> None:
        began = time.perf_counter()
        signal.setitimer(signal.ITIMER_REAL, HANG_SECONDS)
        try:
            counts[kind][one(case)] += 1
        except Hang:
            counts[kind]["hung"] += 1
            failures.append(f"{kind}: HANG over {HANG_SECONDS} s: {repr(case)[:300]}")
        except Exception as exc:  # the failures this fuzz exists to find
            counts[kind]["failed"] += 1
            if len(failures) < 20:
                last = traceback.extract_tb(exc.__traceback__)[-1]
                failures.append(
                    f"{kind}: {type(exc).__name__}: {str(exc)[:200]} "
                    f"({last.filename}:{last.lineno}) from {repr(case)[:200]}"
                )
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        slowest[kind] = max(slowest[kind], time.perf_counter() - began)
        done = sum(sum(c.values()) for c in counts.values())
        if done % 5000 == 0:
            print(f"  {done} cases ({time.perf_counter() - start:.0f} s)", flush=True)

    budget = settings(
        max_examples=max(1, round(args.cases * SHARES[kind])),
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    seed(args.seed)(budget(given(strategy)(record)))()


def _report(
    counts: dict[str, collections.Counter[str]],
    slowest: dict[str, float],
    failures: list[str],
    elapsed: float,
) -> None:
    total = sum(sum(c.values()) for c in counts.values())
    print(f"{total} cases in {elapsed:.0f} s")
    header = (
        f"  {'class':<14} {'cases':>7} {'refused':>8} {'accepted':>9} {'failed':>7} {'hung':>5}"
    )
    print(header + "  slowest case")
    for kind, c in counts.items():
        print(
            f"  {kind:<14} {sum(c.values()):>7} {c['refused']:>8} {c['accepted']:>9} "
            f"{c['failed']:>7} {c['hung']:>5}  {slowest[kind]:.2f} s"
        )
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # KiB on Linux -> GiB
    print(f"  peak resident memory of the whole run: {peak:.2f} GiB (every case ran in it)")
    for line in failures:
        print(f"  {line}")
    failed = sum(c["failed"] + c["hung"] for c in counts.values())
    print(f"failures: {failed} (tracebacks and hangs over {HANG_SECONDS} s)")
    raise SystemExit(1 if failed or peak > 2 else 0)


if __name__ == "__main__":
    main()
