"""`gateplan bench CONFIG.toml`: a benchmark sweep, each run in its own process."""

from __future__ import annotations

import argparse
import sys

HELP = "run a benchmark sweep from a config file"
EXIT_ALL_FAILED = 4  # every run crashed, hung or raised: nothing to compare
EXIT_BELOW_MIN_SUCCESS = 5  # [bench] min_success: a trial set's success rate is below it


def positive_int(text: str) -> int:
    v = int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", help="sweep config (TOML): [bench], [[planners]], [flight]")
    parser.add_argument("--out", help="output folder (default: ./bench-<config name>)")
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=2,
        help="runs at a time (local) or Dask LocalCluster workers (default 2)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="finish the sweep in --out: skip every run already saved",
    )
    parser.add_argument(
        "--executor",
        choices=("local", "dask"),
        default="local",
        help="local processes (default) or dask.distributed",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask scheduler address, e.g. tcp://host:8786 (default: a "
        "LocalCluster on this machine)",
    )
    parser.add_argument(
        "--tls-ca", metavar="FILE", help="with a tls:// --scheduler: the CA certificate (PEM)"
    )
    parser.add_argument(
        "--tls-cert",
        metavar="FILE",
        help="with a tls:// --scheduler: this client's certificate (PEM)",
    )
    parser.add_argument(
        "--tls-key",
        metavar="FILE",
        help="with a tls:// --scheduler: this client's key (PEM), if not in --tls-cert",
    )
    parser.add_argument(
        "--dashboard",
        action="store_true",
        help="dask LocalCluster: serve the dashboard on 127.0.0.1 (off by default)",
    )
    parser.add_argument(
        "--run-timeout",
        type=float,
        metavar="S",
        help="kill a run after S seconds (default: [bench] run_timeout or 300)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from experiments.bench.sweep import SweepOptions, run_sweep
    from experiments.settings import RunTimeout
    from planners.errors import InputError
    from planners.settings import check_value

    if args.run_timeout is not None:
        check_value(RunTimeout, args.run_timeout, "--run-timeout")
    if args.scheduler and args.executor != "dask":
        raise InputError("--scheduler needs --executor dask")
    tls = (args.tls_ca, args.tls_cert, args.tls_key)
    if any(tls) and not args.scheduler:
        raise InputError("--tls-ca/--tls-cert/--tls-key need --scheduler tls://HOST:PORT")
    if args.dashboard and (args.executor != "dask" or args.scheduler):
        raise InputError("--dashboard needs --executor dask without --scheduler")
    security = None
    if any(tls):
        from experiments.bench.executors import tls_security

        security = tls_security(*tls)
    if args.scheduler:
        from experiments.bench.executors import check_scheduler

        check_scheduler(args.scheduler, security)  # before any work
    summary = run_sweep(
        SweepOptions(
            config=args.config,
            out=args.out,
            workers=args.workers,
            resume=args.resume,
            executor=args.executor,
            scheduler=args.scheduler,
            run_timeout=args.run_timeout,
            progress_bar=not args.no_progress,
            security=security,
            dashboard=args.dashboard,
        )
    )
    done = summary.skipped + summary.ran
    print(
        f"{done} of {summary.total} runs ({summary.skipped} from before, {summary.failed} "
        f"failed) in {summary.wall_s:.1f} s; results in {summary.out}/",
        file=sys.stderr,
    )
    print(f"report: {summary.out}/report.md, database: {summary.out}/ompl.db")
    print(f"open it in Planner Arena with: gateplan arena {summary.out}")
    if summary.all_trivial:
        print(
            "gateplan bench: every leg of this sweep is trivial (its straight line is free): "
            "every planner ties; compare planners on a track whose legs are blocked",
            file=sys.stderr,
        )
    if summary.all_failed:
        print(
            f"gateplan bench: no run succeeded; the first failure: {summary.first_failure}",
            file=sys.stderr,
        )
        return EXIT_ALL_FAILED
    return _min_success(args.config, summary.out)


def _min_success(config_path: str, out) -> int:
    """Exit 5 (one line) when [bench] min_success is set and a trial set is below it."""
    from pathlib import Path

    import pandas as pd

    from experiments.bench.config import read_config
    from experiments.trials import below_min_success

    p = read_config(config_path).bench.min_success
    runs = Path(out) / "runs.parquet"
    if p is None or not runs.exists():
        return 0
    line = below_min_success(pd.read_parquet(runs), p)
    if not line:
        return 0
    print(f"gateplan bench: {line} (exit {EXIT_BELOW_MIN_SUCCESS})", file=sys.stderr)
    return EXIT_BELOW_MIN_SUCCESS
