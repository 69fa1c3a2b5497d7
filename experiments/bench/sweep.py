"""A sweep from config to report: enumerate, skip what is done, execute, save, consolidate."""

from __future__ import annotations

import shlex
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from experiments.bench.conditions import finish_conditions, start_conditions, write_conditions
from experiments.bench.config import read_config, resolve_config
from experiments.bench.spec import enumerate_runs
from experiments.bench.storage import RunStore, check_sweep_out
from experiments.settings import SweepConfig
from planners.errors import Interrupted


@dataclass(frozen=True)
class SweepOptions:
    config: str
    out: str | None = None
    workers: int = 2
    resume: bool = False
    executor: str = "local"  # "local" | "dask"
    scheduler: str | None = None
    run_timeout: float | None = None
    isolation: str = "forkserver"  # local executor only: "forkserver" | "subprocess"
    progress_bar: bool = True
    finish: bool = True  # write the OMPL logs, database and report at the end
    security: object | None = None  # dask: a distributed.security.Security for --scheduler
    dashboard: bool = False  # dask LocalCluster: serve the dashboard (on 127.0.0.1)


@dataclass(frozen=True)
class SweepSummary:
    out: str
    total: int
    skipped: int  # already finished before this invocation (resume)
    ran: int
    failed: int  # of all finished runs
    wall_s: float
    first_failure: str = ""  # the first failed run's id and reason ("" when none failed)
    all_trivial: bool = False  # every leg of every finished run has a free straight line

    @property
    def all_failed(self) -> bool:
        """Nothing to compare: every run of the sweep crashed, hung or raised."""
        return self.total > 0 and self.failed >= self.skipped + self.ran


def default_out(config_path: str) -> str:
    return f"bench-{Path(config_path).stem}"


def resume_command(opts: SweepOptions, out: str) -> str:
    parts = ["gateplan", "bench", opts.config, "--out", out, "--resume"]
    if opts.executor != "local":
        parts += ["--executor", opts.executor]
    if opts.scheduler:
        parts += ["--scheduler", opts.scheduler]
    sec = opts.security
    for flag, attr in (
        ("--tls-ca", "tls_ca_file"),
        ("--tls-cert", "tls_client_cert"),
        ("--tls-key", "tls_client_key"),
    ):
        if getattr(sec, attr, None):
            parts += [flag, getattr(sec, attr)]
    if opts.dashboard:
        parts.append("--dashboard")
    if opts.run_timeout is not None:
        parts += ["--run-timeout", f"{opts.run_timeout:g}"]
    return " ".join(shlex.quote(p) for p in parts)


def _raise_interrupt(signum, frame):  # SIGTERM: stop the same clean way as Ctrl-C
    raise KeyboardInterrupt


def run_sweep(opts: SweepOptions, settings: SweepConfig | None = None) -> SweepSummary:
    """Run (or finish, with resume) a sweep; raises Interrupted when interrupted.
    The output folder is locked for the whole sweep: a second one on it is refused.

    `settings`: the sweep already validated (a service job's), taken as if read from the file
    `opts.config` names (`config.resolve_config`); None: that file is read and checked."""
    out = opts.out or default_out(opts.config)
    check_sweep_out(out)  # before the config's plugins or any run: a bad --out is one line
    config = read_config(opts.config) if settings is None else resolve_config(settings, opts.config)
    runs = enumerate_runs(config, opts.run_timeout)
    store = RunStore(out)
    hint = resume_command(opts, out)
    done = store.prepare(config.path, runs, opts.resume, hint)
    try:
        return _run(opts, config, runs, store, done, hint, out)
    finally:
        store.close()


def _run(
    opts: SweepOptions, config, runs, store: RunStore, done: set[str], hint: str, out: str
) -> SweepSummary:
    from tqdm import tqdm

    todo = [r for r in runs if r.run_id not in done]
    failed = sum(
        1
        for rec in store.records()
        if rec["run"]["run_id"] in done and rec["run"]["status"] != "ok"
    )
    bar = tqdm(
        total=len(runs),
        initial=len(done),
        unit="run",
        file=sys.stderr,
        disable=not opts.progress_bar,
        dynamic_ncols=True,
        desc=config.name,
    )
    bar.set_postfix(failed=failed)
    ran = 0
    budgets = {"iterations": config.bench.iterations, "time_limit": config.bench.time_limit}
    budgets["seeds"] = len(config.bench.seed_list)
    cond = start_conditions(opts.workers, budgets)
    write_conditions(out, cond)
    if cond["noisy"]:  # said once, before any run
        bar.write(f"{config.name}: {cond['note']}", file=sys.stderr)
    t0 = time.perf_counter()

    def on_done(record: dict) -> None:
        nonlocal failed, ran
        store.save(record)
        ran += 1
        if record["run"]["status"] != "ok":
            failed += 1
            bar.write(
                f"failed: {record['run']['run_id']}: {record['run']['failure']}", file=sys.stderr
            )
        bar.set_postfix(failed=failed)
        bar.update(1)

    old_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    # A process started in the background by a non-interactive shell inherits SIGINT ignored,
    # and Python then installs no handler: Ctrl-C / kill -INT must still stop the sweep cleanly.
    old_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        if opts.executor == "dask":
            from experiments.bench.executors import run_dask

            run_dask(todo, on_done, opts.workers, opts.scheduler, opts.security, opts.dashboard)
        else:
            from experiments.bench.executors import run_local

            run_local(todo, on_done, opts.workers, str(store.work), store.log_path, opts.isolation)
    except KeyboardInterrupt:
        bar.close()
        write_conditions(out, finish_conditions(cond))
        store.clear_work()
        store.consolidate()
        finished = len(store.finished_ids())
        raise Interrupted(
            [
                f"interrupted: {finished} of {len(runs)} runs finished and saved in {out}",
                f"resume with: {hint}",
            ]
        ) from None
    finally:
        signal.signal(signal.SIGTERM, old_term)
        signal.signal(signal.SIGINT, old_int)
    bar.close()
    wall = time.perf_counter() - t0
    write_conditions(out, finish_conditions(cond))
    store.consolidate()
    if opts.finish:
        finish(out)
    records = store.records()
    bad = [r["run"] for r in records if r["run"]["status"] != "ok"]
    first = f"{bad[0]['run_id']}: {bad[0]['failure']}" if bad else ""
    legs = [leg for r in records for leg in r["legs"]]
    trivial = bool(legs) and all(leg.get("trivial", False) for leg in legs)
    return SweepSummary(out, len(runs), len(done), ran, failed, wall, first, trivial)


def finish(out: str) -> None:
    """The derived outputs: OMPL benchmark logs, their SQLite database, the report."""
    from experiments.bench.ompl_log import write_database
    from experiments.bench.report import build_report

    write_database(out)
    build_report(out)
