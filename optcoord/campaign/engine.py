"""Running a campaign on Dask (dask.distributed): tasks out, Parquet parts in, resumable.

``run_campaign`` binds the output folder to the campaign (``campaign.json`` holds its digest;
another campaign pointed at the folder is refused), reads the keys already in
``results/`` (a Parquet dataset, :func:`pyarrow.dataset.dataset`), and submits the rest:

* to a ``LocalCluster`` (one single-threaded worker process per core, or ``workers``, whose
  stderr is ``workers.log`` in the folder), to an
  existing scheduler (``tcp://HOST:PORT``, or a scheduler file written by ``dask scheduler
  --scheduler-file``), or - ``scheduler="synchronous"`` - in this process, a plain loop;
* at most ``IN_FLIGHT_PER_WORKER`` tasks per worker in flight (a sliding window), each with
  ``retries`` retries; a worker that dies is replaced by the scheduler and its
  tasks rerun elsewhere; a task that still fails becomes a row with status ``error``;
* rows are written by this process only, as they arrive, in parts (``part-*.parquet``, each
  written to a hidden temporary file and renamed, so a part is whole or absent): a key is
  written once, and a rerun skips it;
* a progress bar on a terminal (tasks done, failures, rate, ETA), quiet otherwise;
* Ctrl-C (or any stop) flushes what finished before leaving.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from optcoord import interrupts
from optcoord.campaign.rows import PartWriter, error_row, finished_keys
from optcoord.campaign.spec import Campaign, load_campaign
from optcoord.campaign.tasks import run_task, task_key
from optcoord.errors import SpecError
from optcoord.io.documents import read_json
from optcoord.io.staged_output import write_files

__all__ = ["CampaignOutcome", "bound_campaign", "connect", "run_campaign"]

IN_FLIGHT_PER_WORKER = 64
"""Tasks submitted ahead per worker: the client and scheduler hold a bounded window of
futures however large the campaign (10^6 tasks are not all submitted at once)."""


@dataclass(frozen=True)
class CampaignOutcome:
    """What one invocation did."""

    total: int
    skipped: int
    ran: int
    errors: int
    interrupted: bool
    seconds: float


def _stamp(stamp: Path) -> dict[str, Any]:
    """A results folder's ``campaign.json``: the digest and source of its campaign."""
    held = read_json(stamp)
    if not isinstance(held, dict) or not isinstance(held.get("digest"), str):
        raise SpecError(
            str(stamp), "digest", "expected the JSON object optcoord writes ({digest, source})"
        )
    return held


def bound_campaign(out_dir: str | Path) -> Campaign:
    """The campaign a results folder belongs to: its ``campaign.json`` names the file, which
    is read again and must have the same digest (a file edited since is refused).

    Raises
    ------
    SpecError
        For a folder that holds no campaign, or a campaign file gone or changed.
    """
    stamp = Path(out_dir) / "campaign.json"
    if not stamp.is_file():
        raise SpecError(str(out_dir), "campaign.json", "missing: not a campaign's results folder")
    held = _stamp(stamp)
    source = held.get("source")
    if not isinstance(source, str) or not Path(source).is_file():
        raise SpecError(str(stamp), "source", f"the campaign file {source!r} is not there any more")
    campaign = load_campaign(source)
    if campaign.digest != held["digest"]:
        raise SpecError(
            source, "(digest)", f"the file changed since {out_dir} was started: restore it"
        )
    return campaign


def _bind(campaign: Campaign, out_dir: Path) -> None:
    """Create the folder or check it belongs to this campaign (resumed, never replaced)."""
    stamp = out_dir / "campaign.json"
    if out_dir.exists() and not out_dir.is_dir():
        raise SpecError("command line", "--out", f"{out_dir} exists and is not a folder")
    if stamp.exists() or stamp.is_symlink():
        held = _stamp(stamp)
        if held["digest"] != campaign.digest:
            raise SpecError(
                "command line",
                "--out",
                f"{out_dir} holds the results of another campaign ({held.get('source')}); "
                "give a new folder",
            )
        return
    if out_dir.is_dir() and any(out_dir.iterdir()):
        raise SpecError("command line", "--out", f"{out_dir} is not empty and not a campaign")
    (out_dir / "results").mkdir(parents=True, exist_ok=True)
    source = Path(campaign.source)  # absolute: `campaign summary DIR` runs from anywhere
    named = str(source.resolve()) if source.is_file() else campaign.source
    stamp_text = json.dumps({"digest": campaign.digest, "source": named}, indent=2)
    write_files({stamp: stamp_text.encode()}, result=False)


@contextmanager
def connect(scheduler: str | None, workers: int | None, log: Path | None = None) -> Iterator[Any]:
    """A Dask client: of a new LocalCluster (``workers`` single-threaded processes, default
    one per core, every socket on 127.0.0.1: the dashboard serves the workers' logs and call
    stacks, so it is not offered to the network) when ``scheduler`` is None, else of the
    scheduler at that address or in that scheduler file.  ``log``: the file the local
    cluster's workers write their stderr to (:func:`_local_cluster`)."""
    from dask.distributed import Client

    if scheduler is None:
        n = workers or os.cpu_count() or 1
        with _local_cluster(n, log) as cluster, Client(cluster) as client:
            yield client
    elif scheduler.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
        with Client(scheduler) as client:
            yield client
    else:
        with Client(scheduler_file=scheduler) as client:
            yield client


WORKER_LOG = "workers.log"
"""The local cluster's worker processes write their stderr here, in the campaign's folder."""


@contextmanager
def _local_cluster(n: int, log: Path | None) -> Iterator[Any]:
    """A LocalCluster of ``n`` single-threaded worker processes on 127.0.0.1, whose stderr is
    the file ``log`` (appended to) when given.

    A worker process inherits the stderr of this one at its spawn; while the cluster starts,
    file descriptor 2 is the log, so the workers' own output - a ``KeyboardInterrupt`` traceback
    of a worker still importing when a terminal's Ctrl-C reaches the whole process group (before
    its preload ignores SIGINT), a crash, Dask's messages - goes there and not to the terminal,
    which shows the campaign's own lines only.  Anything this process writes to stderr during
    the start goes there too.  A SIGINT or SIGTERM during the start is raised once the cluster is
    up (:func:`optcoord.interrupts.deferred`), and the cluster is closed."""
    import dask
    from dask.distributed import LocalCluster

    settings = {
        "n_workers": n,
        "threads_per_worker": 1,
        "processes": True,
        "host": "127.0.0.1",  # the scheduler, the workers and the dashboard: loopback only
        "dashboard_address": "127.0.0.1:0",
        # CRITICAL: a failed task comes back as its row's message, and transport errors of a
        # cluster shutting down (a heartbeat to a closed scheduler) are not the user's
        "silence_logs": logging.CRITICAL,
        "preload": ["optcoord.campaign.worker_setup"],  # workers ignore Ctrl-C
    }
    # a worker's statistical profiler samples the running task's stack 100 times a second on
    # the worker's event loop, holding the GIL: about 4% of a task here (the dashboard's
    # Profile page stays empty); the workers take the configuration in force at their start
    unprofiled = {"distributed.worker.profile.enabled": False}
    with ExitStack() as stack:
        # held while it starts: a cluster interrupted half started is closed only at the
        # interpreter's exit, with a traceback; once up, the signal is raised here and closes it
        with interrupts.deferred(), _stderr_to(log), dask.config.set(unprofiled):
            cluster = stack.enter_context(LocalCluster(**settings))
        yield cluster


@contextmanager
def _stderr_to(log: Path | None) -> Iterator[None]:
    """File descriptor 2 appended to ``log`` for the block (a process spawned meanwhile keeps
    it), restored after; nothing when ``log`` is None."""
    if log is None:
        yield
        return
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(log, "ab") as sink:
            os.dup2(sink.fileno(), 2)
            yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)


def _progress(total: int) -> Any:
    from optcoord import progress

    return progress.bar(total, "campaign", unit="task", smoothing=0.1)


def run_campaign(
    campaign: Campaign,
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    retries: int = 2,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> CampaignOutcome:
    """Run every task of ``campaign`` not yet in ``out_dir`` (module docstring).

    ``on_row`` is called with each row as it is written (tests use it to act mid-run).
    """
    out = Path(out_dir)
    _bind(campaign, out)
    done = finished_keys(out)
    tasks = [
        (i, seed)
        for seed in range(campaign.seeds)
        for i, method in enumerate(campaign.methods)
        if task_key(campaign, method, seed) not in done
    ]
    total = campaign.seeds * len(campaign.methods)
    writer, bar = PartWriter(out), _progress(len(tasks))
    started, errors, ran, interrupted = time.monotonic(), 0, 0, False

    def keep(row: dict[str, Any]) -> None:
        nonlocal errors, ran
        writer.add(row)
        ran += 1
        errors += row["status"] == "error"
        bar.update(1)
        bar.set_postfix(failures=errors, refresh=False)
        if on_row is not None:
            on_row(row)

    try:
        if scheduler == "synchronous":
            for i, seed in tasks:
                keep(run_task(campaign, i, seed))
        elif tasks:
            _distributed(campaign, tasks, (scheduler, workers, out / WORKER_LOG), retries, keep)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        writer.flush()
        bar.close()
    return CampaignOutcome(
        total, total - len(tasks), ran, errors, interrupted, time.monotonic() - started
    )


def _distributed(
    campaign: Campaign,
    tasks: list[tuple[int, int]],
    cluster: tuple[str | None, int | None, Path],
    retries: int,
    keep: Callable[[dict[str, Any]], None],
) -> None:
    """The tasks on the cluster ``(scheduler, workers, worker log)`` of :func:`connect`."""
    from dask.distributed import as_completed

    with connect(*cluster) as client:
        with interrupts.deferred():
            shared = client.scatter(campaign, broadcast=True)
            width = IN_FLIGHT_PER_WORKER * max(1, len(client.scheduler_info()["workers"]))
        where: dict[str, tuple[int, int]] = {}
        pending = iter(tasks)

        def submit() -> Any | None:
            nxt = next(pending, None)
            if nxt is None:
                return None
            i, seed = nxt
            key = f"task-{task_key(campaign, campaign.methods[i], seed)}"
            where[key] = (i, seed)
            return client.submit(run_task, shared, i, seed, key=key, retries=retries, pure=False)

        first = [f for f in (submit() for _ in range(width)) if f is not None]
        running = as_completed(first)
        try:
            for future in running:
                i, seed = where.pop(future.key)
                try:
                    with interrupts.deferred():
                        row = future.result()
                except Exception as exc:  # the engine's failure, after the retries
                    method = campaign.methods[i]
                    key = task_key(campaign, method, seed)
                    why = f"{type(exc).__name__}: {exc}"
                    row = error_row(key, seed, method.label, method.job, why)
                keep(row)
                future.release()
                refill = submit()
                if refill is not None:
                    running.add(refill)
        finally:
            running.clear()
