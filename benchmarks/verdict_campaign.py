"""Benchmark: do the verdicts stay true on random networks?  A campaign over four generator
families, each run with Theorem 1 (no delays) and Theorem 2 (delays 0.02-0.08 s).

For every (family, theorem) it prints how many runs

* errored (an exception inside the task),
* were not trusted (run consistency: the simulated run is not a solution of its closed loop),
* broke the gain conditions (the theorem's hypotheses),
* did not reach consensus by the horizon (the conclusion),
* failed proof point (a) (monotone extremes) or (b) (contraction (18)-(19)) on the simulated
  run, and for how many of the contraction failures the Filippov range checker finds a genuine
  solution of the closed loop that breaks the proof step too,

and the tasks' median time.  The tasks run in a process pool of two (the campaign engine's
overhead is measured by ``benchmarks/campaign.py``).

    python benchmarks/verdict_campaign.py [--seeds 8] [--agents 8 12]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from problems import FAMILIES, verdict_campaign


def _one(args: tuple[str, int, int, int, int]) -> dict[str, Any]:
    from optcoord.campaign.tasks import run_task

    family, theorem, seeds, agents, seed = args
    row = run_task(verdict_campaign(family, theorem, seeds, agents), 0, seed)
    verdicts = json.loads(row["verdicts"] or "{}")
    explained = verdicts.get("filippov", {}).get("message", "")
    lyap = verdicts.get("lyapunov", {})
    parts = (lyap.get("witness") or lyap.get("counterexample") or {}) if lyap else {}
    return {
        "family": family,
        "theorem": theorem,
        "error": row["status"] == "error",
        "message": row["message"],
        "trusted": verdicts.get("consistency", {}).get("holds", False),
        "hypotheses": verdicts.get("gain_conditions", {}).get("holds", False),
        "reached": bool(row["reached"]),
        "monotone": parts.get("monotone", {}).get("holds", False),
        "contraction": parts.get("contraction", {}).get("holds", False),
        "genuine": bool(row["proof_genuine_failure"]),
        "seconds": row["seconds"],
        "seed": seed,
        "agents": agents,
        "explained": explained,
        "still_contracting": row["spread_final"] <= 0.9 * row["spread_half"],
        "row": row,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=8, help="seeds per cell (default 8)")
    parser.add_argument("--agents", type=int, nargs="+", default=[8, 12])
    parser.add_argument("--out", help="write each campaign's summary.json and summary.html here")
    args = parser.parse_args()
    jobs = [
        (family, theorem, args.seeds, agents, seed)
        for family in FAMILIES
        for theorem in (1, 2)
        for agents in args.agents
        for seed in range(args.seeds)
    ]
    begin = time.perf_counter()
    with ProcessPoolExecutor(2) as pool:
        rows = list(pool.map(_one, jobs))
    wall = time.perf_counter() - begin
    print(f"{len(rows)} runs in {wall:.0f} s on 2 processes\n")
    head = "family theorem runs error untrusted hypotheses_fail not_reached monotone_fail "
    head += "contraction_fail genuine median_s"
    print("| " + " | ".join(head.split()) + " |")
    print("|" + "---|" * len(head.split()))
    for family in FAMILIES:
        for theorem in (1, 2):
            cell = [r for r in rows if r["family"] == family and r["theorem"] == theorem]
            ok = [r for r in cell if not r["error"]]
            count = sum
            genuine = [r for r in ok if r["genuine"]]
            print(
                f"| {family} | {theorem} | {len(cell)} | {count(r['error'] for r in cell)} | "
                f"{count(not r['trusted'] for r in ok)} | {count(not r['hypotheses'] for r in ok)} "
                f"| {count(not r['reached'] for r in ok)} | {count(not r['monotone'] for r in ok)} "
                f"| {count(not r['contraction'] for r in ok)} | {len(genuine)} | "
                f"{statistics.median(r['seconds'] for r in cell):.2f} |"
            )
    print()
    _summaries(rows, args)
    for r in rows:
        if r["error"] or not (r["trusted"] and r["monotone"] and r["contraction"]):
            what = "error" if r["error"] else ""
            what += "" if r["trusted"] else " untrusted"
            what += "" if r["monotone"] else " monotone"
            what += "" if r["contraction"] else " contraction"
            print(f"{r['family']} thm{r['theorem']} n={r['agents']} seed {r['seed']}:{what}")
            if r["error"]:
                print(f"    {r['message'][:200]}")
            if r["explained"]:
                print(f"    {r['explained'][:400]}")
        if not r["error"] and not r["reached"]:
            how = "still contracting" if r["still_contracting"] else "stalled"
            print(f"{r['family']} thm{r['theorem']} n={r['agents']} seed {r['seed']}: not reached "
                  f"by the horizon, {how} (spread {r['row']['spread_half']:.3g} at half the "
                  f"horizon, {r['row']['spread_final']:.3g} at its end)")  # fmt: skip


def _summaries(rows: list[dict[str, Any]], args: argparse.Namespace) -> None:
    """Each campaign's summary, written as ``optcoord campaign`` writes it."""
    import tempfile
    from pathlib import Path

    import pyarrow as pa

    from optcoord.campaign.rows import COLUMNS, schema
    from optcoord.campaign.summary import write_summary

    root = Path(args.out or tempfile.mkdtemp(prefix="verdict-campaign-"))
    written = 0
    for family in FAMILIES:
        for theorem in (1, 2):
            for agents in args.agents:
                which = (family, theorem, agents)
                cell = [r["row"] for r in rows if (r["family"], r["theorem"], r["agents"]) == which]
                table = pa.Table.from_pylist([{c: r[c] for c in COLUMNS} for r in cell], schema())
                out = root / f"{family}-thm{theorem}-n{agents}"
                out.mkdir(parents=True, exist_ok=True)
                write_summary(verdict_campaign(family, theorem, args.seeds, agents), table, out)
                written += (out / "summary.html").exists()
    print(f"{written} summaries written under {root}\n")


if __name__ == "__main__":
    main()
