"""Executors: hand each run to an isolated process, report each record as soon as it exists.

Both take the runs still to do and a callback `on_done(record)` called in the main thread,
in completion order. On KeyboardInterrupt they kill what is in flight and re-raise, so the
caller can consolidate what finished; a killed run is never reported.
"""

from __future__ import annotations

import logging
import os
import signal
import sys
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
from planners.errors import InputError

OnDone = Callable[[dict], None]


def run_local(
    specs: list[RunSpec],
    on_done: OnDone,
    workers: int,
    work_dir: str,
    log_path: Callable[[str], str],
    isolation: str = "forkserver",
) -> None:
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


DASHBOARD = "127.0.0.1:8787"
CONNECT_TIMEOUT_S = 10.0


def local_cluster(workers: int, dashboard: bool = False):
    """A LocalCluster only this user's processes can use: scheduler, workers (and the
    dashboard, when asked for) bound to 127.0.0.1, TLS with a temporary self-signed
    certificate between them (another user on the machine cannot connect), and without a
    dashboard no HTTP routes at all (the scheduler always opens an HTTP port: it serves none)."""
    import dask
    from dask.distributed import LocalCluster

    settings = {"distributed.worker.daemon": False}
    if not dashboard:
        settings.update(
            {"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": []}
        )
    from distributed.security import Security

    security = Security.temporary()  # a throw-away self-signed certificate (`cryptography`)
    # Workers start with SIGINT ignored (kept across exec): Ctrl-C in a terminal reaches
    # the whole process group, and it is this process that stops the sweep cleanly.
    # Non-daemonic workers may have children: each keeps a forkserver for its runs.
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with dask.config.set(settings):
            return LocalCluster(
                n_workers=max(0, workers),
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                security=security,
                dashboard_address=DASHBOARD if dashboard else None,
                scheduler_kwargs=None
                if dashboard
                else {"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                silence_logs=logging.ERROR,
            )
    finally:
        signal.signal(signal.SIGINT, old)


def tls_security(ca: str | None, cert: str | None, key: str | None):
    """`--tls-ca/--tls-cert/--tls-key` as a Security that refuses unencrypted connections;
    None when none is given. Every file is checked before any work."""
    given = {"--tls-ca": ca, "--tls-cert": cert, "--tls-key": key}
    if not any(given.values()):
        return None
    missing = [flag for flag, v in given.items() if not v and flag != "--tls-key"]
    if missing:
        raise InputError(f"{', '.join(missing)}: needed with the other --tls-* options")
    for flag, path in given.items():
        if path and not (os.path.isfile(path) and os.access(path, os.R_OK)):
            raise InputError(f"{flag} {path}: no such readable file")
    from distributed.security import Security

    return Security(
        tls_ca_file=ca, tls_client_cert=cert, tls_client_key=key, require_encryption=True
    )


def check_scheduler(scheduler: str, security=None, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Before any work: `scheduler` parses as a Dask address, its protocol fits the TLS
    options, and its port answers within `timeout` s. One line otherwise."""
    import socket

    from distributed.comm.addressing import parse_address, parse_host_port

    label = f"--scheduler {scheduler}"
    try:
        scheme, location = parse_address(scheduler)
        host, port = parse_host_port(location)
    except ValueError as e:
        raise InputError(f"{label}: not a scheduler address ({e}); e.g. tcp://host:8786") from None
    if scheme not in ("tcp", "tls"):
        raise InputError(f"{label}: unsupported protocol {scheme!r} (tcp:// or tls://)")
    if scheme == "tls" and security is None:
        raise InputError(f"{label}: a tls:// scheduler needs --tls-ca and --tls-cert")
    if scheme == "tcp" and security is not None:
        raise InputError(f"{label}: --tls-* options need a tls:// address")
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as e:
        raise InputError(f"{label}: cannot connect ({e.strerror or e})") from None


def connect(scheduler: str, security=None, timeout: float = CONNECT_TIMEOUT_S):
    """A Client of the scheduler at `scheduler`, or one line saying why not."""
    from dask.distributed import Client

    check_scheduler(scheduler, security, timeout)
    try:
        return Client(scheduler, security=security, timeout=timeout)
    except Exception as e:  # TLS handshake, version mismatch, ...: still one line
        raise InputError(
            f"--scheduler {scheduler}: cannot connect ({type(e).__name__}: {e})"
        ) from None


def run_dask(
    specs: list[RunSpec],
    on_done: OnDone,
    workers: int,
    scheduler: str | None = None,
    security=None,
    dashboard: bool = False,
) -> None:
    """The same runs on dask.distributed: a LocalCluster of `workers` single-threaded worker
    processes, or the cluster at `scheduler`. Each task runs its run in a process of its own."""
    from dask.distributed import Client, as_completed

    cluster = None
    if scheduler:
        client = connect(scheduler, security)
    else:
        cluster = local_cluster(max(1, workers), dashboard)
        client = Client(cluster)
        if dashboard:
            print(f"dask dashboard: {cluster.dashboard_link}", file=sys.stderr, flush=True)
    futures = {}
    try:
        for s in specs:
            fut = client.submit(
                dask_task, s.to_dict(), key=f"gateplan-run-{s.run_id}", pure=False, retries=0
            )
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
