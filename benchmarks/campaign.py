"""Benchmark: the campaign engine on Dask against a plain loop.

One campaign of sign-consensus tasks run three ways.  ``--task short`` (the default): random
ring-plus-chords networks of 6 agents, Theorem 1 gains, horizon ``--horizon`` s (about
50-150 ms per task here); ``--task realistic``: directed Erdos-Renyi networks of 8 agents, 3
matrices per period, Theorem 1 gains, 20 s (0.25-0.37 s per task here), with the CPU time of each
stage of a task (draw, simulation, the three checkers) over ``--breakdown`` seeds:

* the named baseline: a plain loop over the same tasks in this process (``run_task``);
* the engine on a LocalCluster with 1 worker: its overhead per task against the loop;
* the engine with 2 workers: tasks per second and the scaling efficiency
  (rate(2) / (2 rate(1))).

The loop and the 1-worker engine are timed in ``--rounds`` pairs on one cluster, the order
alternating from pair to pair, and the overhead is the median of the pairs' overheads (with
their range): this machine's speed drifts by 10-60% within a minute, so that one pair can read
anything from -15% to +60%, while a pair's two halves, a few seconds apart, mostly share one
speed.  Each engine run is a whole ``run_campaign`` (its connection, the campaign scattered to
the worker, the rows written), so its fixed cost falls on ``--seeds`` tasks.

Also the peak resident memory of each worker (psutil, via ``client.run``).  The cluster's
start-up is timed apart and not counted against the tasks.

    python benchmarks/campaign.py [--seeds 60] [--horizon 6] [--task realistic] [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from dask.distributed import Client

from optcoord.campaign.engine import connect, run_campaign
from optcoord.campaign.spec import campaign_from_dict
from optcoord.campaign.tasks import run_task


def _breakdown(campaign, seeds: int) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """CPU seconds per task in each stage, over ``seeds`` tasks."""
    from optcoord.campaign.generator import draw_problem
    from optcoord.consensus.simulation import simulate_event_driven
    from optcoord.io.problem_file import problem_from_dict
    from optcoord.jobs.synth_gains import (
        instant_matrices,
        prepare_sign_consensus,
        run_consistency,
        verify_trajectory,
    )
    from verify.filippov import check_tied_extremes

    stages = dict.fromkeys(("draw and read", "simulation", "gain and Lyapunov checks",
                            "run consistency", "tied extremes (when point (a) fails)"),
                           0.0)  # fmt: skip
    for seed in range(seeds):
        clock = time.process_time()
        data, _ = draw_problem(campaign, seed)
        problem = problem_from_dict(data, source="benchmark")
        plan = prepare_sign_consensus(problem, theorem=1, objective="report")
        stages["draw and read"] += time.process_time() - clock
        clock = time.process_time()
        traj = simulate_event_driven(
            problem.network, plan.x0, plan.synthesizer, horizon=plan.horizon
        )
        stages["simulation"] += time.process_time() - clock
        clock = time.process_time()
        mats = instant_matrices(problem, traj.matrix_index)
        args = (problem.network, traj.t, traj.x, traj.switch_times, mats, traj.alpha)
        _, lyapunov = verify_trajectory(*args, theorem=1)
        stages["gain and Lyapunov checks"] += time.process_time() - clock
        clock = time.process_time()
        consistency = run_consistency(problem, traj.t, traj.x, traj.switch_times, traj.alpha)
        stages["run consistency"] += time.process_time() - clock
        clock = time.process_time()
        if consistency.holds and not lyapunov.holds:  # as run_plan does
            check_tied_extremes(traj.t, traj.x, traj.switch_times, traj.alpha)
        stages["tied extremes (when point (a) fails)"] += time.process_time() - clock
    return {k: v / seeds for k, v in stages.items()}


TASKS = {
    "short": {"family": "ring_chords", "agents": 6, "p": 0.15, "matrices": 3},
    "realistic": {
        "family": "erdos_renyi", "agents": 8, "p": 0.3, "matrices": 3, "horizon": 20.0,
        "complete": True,
    },
}  # fmt: skip
"""The generator of each task size (``short`` takes ``--horizon``)."""


def _campaign(seeds: int, generator: dict[str, object]):  # type: ignore[no-untyped-def]
    return campaign_from_dict(
        {
            "campaign": {"seeds": seeds},
            "generator": {"delay": [0.0, 0.0], **generator},
            "methods": [{"job": "synth_gains", "theorem": 1, "objective": "report"}],
        },
        source="benchmark.toml",
    )


def _memory(client: Client) -> list[float]:
    import psutil

    def rss() -> float:
        return float(psutil.Process().memory_info().rss) / 2**20

    return sorted(client.run(rss).values())


def _engine_run(client: Client, campaign) -> float:  # type: ignore[no-untyped-def]
    """Seconds for one whole campaign on the cluster of ``client`` (its start-up not counted)."""
    with tempfile.TemporaryDirectory() as scratch:
        start = time.perf_counter()
        run_campaign(campaign, Path(scratch) / "out", scheduler=client.scheduler.address)
        return time.perf_counter() - start


def _pairs(campaign, seeds: int, rounds: int):  # type: ignore[no-untyped-def]
    """``rounds`` pairs (loop seconds, 1-worker engine seconds) on one cluster, the order
    alternating; the cluster's start-up and its worker's memory."""
    begin = time.perf_counter()
    with connect(None, 1) as client:
        client.run(run_task, campaign, 0, 0)  # imports and caches on the worker, not counted
        startup = time.perf_counter() - begin
        pairs = []
        for r in range(rounds):
            if r % 2 == 0:
                loop = _loop(campaign, seeds)
                one = _engine_run(client, campaign)
            else:
                one = _engine_run(client, campaign)
                loop = _loop(campaign, seeds)
            pairs.append((loop, one))
            print(f"  pair {r + 1}: loop {loop:.2f} s, engine {one:.2f} s, overhead "
                  f"{100 * (one / loop - 1):+.1f}%", flush=True)  # fmt: skip
        return pairs, startup, _memory(client)


def _two_workers(campaign) -> tuple[float, float, list[float]]:  # type: ignore[no-untyped-def]
    """Seconds for the campaign on 2 workers, the cluster's start-up, the workers' memory."""
    begin = time.perf_counter()
    with connect(None, 2) as client:
        client.run(run_task, campaign, 0, 0)  # imports and caches on every worker
        startup = time.perf_counter() - begin
        return _engine_run(client, campaign), startup, _memory(client)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=60, help="tasks per campaign")
    parser.add_argument("--horizon", type=float, default=6.0, help="horizon of a short task")
    parser.add_argument("--task", choices=("short", "realistic"), default="short")
    parser.add_argument("--breakdown", type=int, default=5, help="seeds timed stage by stage")
    parser.add_argument("--rounds", type=int, default=5, help="pairs of loop and 1-worker runs")
    args = parser.parse_args()
    generator = {"horizon": args.horizon, **TASKS[args.task]}  # realistic: its own 20 s
    campaign = _campaign(args.seeds, generator)
    if args.task == "realistic":
        for stage, cpu in _breakdown(campaign, args.breakdown).items():
            print(f"per task, {stage}: {cpu:.3f} s CPU")
    run_task(campaign, 0, 0)  # imports and caches, not counted
    pairs, startup1, mem1 = _pairs(campaign, args.seeds, args.rounds)
    two, startup2, mem2 = _two_workers(campaign)
    overheads = sorted(one / loop - 1 for loop, one in pairs)
    loop = statistics.median(p[0] for p in pairs)
    one = statistics.median(p[1] for p in pairs)
    per_task = loop / args.seeds
    print(
        f"plain loop (baseline): {args.seeds} tasks in {loop:.2f} s (median of {len(pairs)}), "
        f"{1e3 * per_task:.1f} ms per task, {args.seeds / loop:.2f} tasks/s"
    )
    middle = statistics.median(overheads)
    print(
        f"engine, 1 worker: {one:.2f} s (median), {args.seeds / one:.2f} tasks/s; overhead "
        f"{100 * middle:+.1f}% of a task, {1e3 * middle * per_task:.1f} ms (median of the "
        f"pairs; from {100 * overheads[0]:+.1f}% to {100 * overheads[-1]:+.1f}%; cluster "
        f"start-up {startup1:.1f} s, not counted)"
    )
    print(
        f"engine, 2 workers: {two:.2f} s, {args.seeds / two:.2f} tasks/s; scaling "
        f"efficiency {one / (2 * two):.2f} (cluster start-up {startup2:.1f} s)"
    )
    print(f"worker memory (RSS, MiB): 1 worker {mem1}, 2 workers {mem2}")
    print(f"ratio engine(1 worker) / plain loop: {1 + middle:.3f} (median of the pairs)")


def _loop(campaign, seeds: int) -> float:  # type: ignore[no-untyped-def]
    """Seconds for the named baseline: the tasks one after another in this process."""
    start = time.perf_counter()
    for seed in range(seeds):
        run_task(campaign, 0, seed)
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
