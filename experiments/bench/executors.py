"""Executors: hand each run to an isolated process, report each record as soon as it exists.

Both take the runs still to do and a callback `on_done(record)` called in the main thread,
in completion order. On KeyboardInterrupt they kill what is in flight and re-raise, so the
caller can consolidate what finished; a killed run is never reported.
"""

from __future__ import annotations

import logging
import signal
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

from experiments.bench.isolation import (
    Interrupted,
    LiveProcesses,
    dask_task,
    run_in_forkserver,
    run_in_subprocess,
)
from experiments.bench.spec import RunSpec
from experiments.bench.worker import failure_record

OnDone = Callable[[dict], None]


def run_local(specs: list[RunSpec], on_done: OnDone, workers: int, work_dir: str,
              log_path: Callable[[str], str], isolation: str = "forkserver") -> None:
    """`workers` runs at a time, each in its own process (forked from a preloaded server, or
    a fresh interpreter with isolation='subprocess'); threads here only wait for them."""
    live = LiveProcesses()
    run_one = run_in_forkserver if isolation == "forkserver" else run_in_subprocess
    pool = ThreadPoolExecutor(max_workers=max(1, workers), thread_name_prefix="gateplan-run")
    futures = {pool.submit(run_one, s, work_dir, log_path(s.run_id), live): s for s in specs}
    pending = set(futures)
    try:
        while pending:
            done, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
            for f in sorted(done, key=lambda f: futures[f].index):
                try:
                    record = f.result()
                except Interrupted:
                    continue
                except Exception as e:  # the executor itself failed on this run: record it
                    record = failure_record(futures[f], f"executor error: {type(e).__name__}: {e}")
                on_done(record)
    except BaseException:
        live.kill_all()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def run_dask(specs: list[RunSpec], on_done: OnDone, workers: int,
             scheduler: str | None = None) -> None:
    """The same runs on dask.distributed: a LocalCluster of `workers` single-threaded worker
    processes, or the cluster at `scheduler`. Each task runs its run in a process of its own."""
    import dask
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        # Workers start with SIGINT ignored (kept across exec): Ctrl-C in a terminal reaches
        # the whole process group, and it is this process that stops the sweep cleanly.
        # Non-daemonic workers may have children: each keeps a forkserver for its runs.
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            with dask.config.set({"distributed.worker.daemon": False}):
                cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1,
                                       processes=True, dashboard_address=None,
                                       silence_logs=logging.ERROR)
        finally:
            signal.signal(signal.SIGINT, old)
        client = Client(cluster)
    futures = {}
    try:
        for s in specs:
            fut = client.submit(dask_task, s.to_dict(), key=f"gateplan-run-{s.run_id}",
                                pure=False, retries=0)
            futures[fut.key] = (fut, s)
        for fut in as_completed([f for f, _ in futures.values()]):
            spec = futures[fut.key][1]
            try:
                record = fut.result()
            except Exception as e:  # e.g. the Dask worker itself died (KilledWorker)
                record = failure_record(spec, f"dask: {type(e).__name__}: {e}")
            on_done(record)
    except BaseException:
        client.cancel([f for f, _ in futures.values()], force=True)
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
