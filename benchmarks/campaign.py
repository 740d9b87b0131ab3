"""Benchmark: the campaign engine on Dask against a plain loop.

One campaign of sign-consensus tasks (random ring-plus-chords networks of 6 agents, Theorem 1
gains, horizon ``--horizon`` s; about 50-150 ms per task here) run three ways:

* the named baseline: a plain loop over the same tasks in this process (``run_task``);
* the engine on a LocalCluster with 1 worker: its overhead per task against the loop;
* the engine with 2 workers: tasks per second and the scaling efficiency
  (rate(2) / (2 rate(1))).

Also the peak resident memory of each worker (psutil, via ``client.run``).  The cluster's
start-up is timed apart and not counted against the tasks.

    python benchmarks/campaign.py [--seeds 60] [--horizon 6]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from dask.distributed import Client

from optcoord.campaign.engine import connect, run_campaign
from optcoord.campaign.spec import campaign_from_dict
from optcoord.campaign.tasks import run_task


def _campaign(seeds: int, horizon: float):  # type: ignore[no-untyped-def]
    return campaign_from_dict(
        {
            "campaign": {"seeds": seeds},
            "generator": {
                "family": "ring_chords",
                "agents": 6,
                "p": 0.15,
                "matrices": 3,
                "horizon": horizon,
                "delay": [0.0, 0.0],
            },
            "methods": [{"job": "synth_gains", "theorem": 1, "objective": "report"}],
        },
        source="benchmark.toml",
    )


def _memory(client: Client) -> list[float]:
    import psutil

    def rss() -> float:
        return float(psutil.Process().memory_info().rss) / 2**20

    return sorted(client.run(rss).values())


def _engine(campaign, workers: int) -> tuple[float, float, list[float]]:  # type: ignore[no-untyped-def]
    begin = time.perf_counter()
    with connect(None, workers) as client:
        client.run(run_task, campaign, 0, 0)  # imports and caches on every worker, not counted
        startup = time.perf_counter() - begin
        with tempfile.TemporaryDirectory() as scratch:
            start = time.perf_counter()
            run_campaign(campaign, Path(scratch) / "out", scheduler=client.scheduler.address)
            seconds = time.perf_counter() - start
        return seconds, startup, _memory(client)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=60)
    parser.add_argument("--horizon", type=float, default=6.0)
    args = parser.parse_args()
    campaign = _campaign(args.seeds, args.horizon)
    run_task(campaign, 0, 0)  # imports and caches, not counted
    start = time.perf_counter()
    for seed in range(args.seeds):
        run_task(campaign, 0, seed)
    loop = time.perf_counter() - start
    per_task = loop / args.seeds
    print(
        f"plain loop (baseline): {args.seeds} tasks in {loop:.2f} s, "
        f"{1e3 * per_task:.1f} ms per task, {args.seeds / loop:.2f} tasks/s"
    )
    one, startup1, mem1 = _engine(campaign, 1)
    two, startup2, mem2 = _engine(campaign, 2)
    overhead = (one - loop) / args.seeds
    print(
        f"engine, 1 worker: {one:.2f} s, {args.seeds / one:.2f} tasks/s; overhead "
        f"{1e3 * overhead:.1f} ms per task = {100 * overhead / per_task:.1f}% of a task "
        f"(cluster start-up {startup1:.1f} s, not counted)"
    )
    print(
        f"engine, 2 workers: {two:.2f} s, {args.seeds / two:.2f} tasks/s; scaling "
        f"efficiency {one / (2 * two):.2f} (cluster start-up {startup2:.1f} s)"
    )
    print(f"worker memory (RSS, MiB): 1 worker {mem1}, 2 workers {mem2}")
    print(f"ratio engine(1 worker) / plain loop: {one / loop:.3f}")


if __name__ == "__main__":
    main()
