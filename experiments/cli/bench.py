"""`gateplan bench CONFIG.toml`: a benchmark sweep, each run in its own process."""

from __future__ import annotations

import argparse
import sys

HELP = "run a benchmark sweep from a config file"


def positive_int(text: str) -> int:
    v = int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", help="sweep config (TOML): [bench], [[planners]], [flight]")
    parser.add_argument("--out", help="output folder (default: ./bench-<config name>)")
    parser.add_argument("--workers", type=positive_int, default=2,
                        help="runs at a time (local) or Dask LocalCluster workers (default 2)")
    parser.add_argument("--resume", action="store_true",
                        help="finish the sweep in --out: skip every run already saved")
    parser.add_argument("--executor", choices=("local", "dask"), default="local",
                        help="local processes (default) or dask.distributed")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="Dask scheduler address, e.g. tcp://host:8786 (default: a "
                             "LocalCluster on this machine)")
    parser.add_argument("--run-timeout", type=float, metavar="S",
                        help="kill a run after S seconds (default: [bench] run_timeout or 300)")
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
    summary = run_sweep(SweepOptions(
        config=args.config, out=args.out, workers=args.workers, resume=args.resume,
        executor=args.executor, scheduler=args.scheduler, run_timeout=args.run_timeout,
        progress_bar=not args.no_progress,
    ))
    done = summary.skipped + summary.ran
    print(f"{done} of {summary.total} runs ({summary.skipped} from before, {summary.failed} "
          f"failed) in {summary.wall_s:.1f} s; results in {summary.out}/", file=sys.stderr)
    print(f"report: {summary.out}/report.md, database: {summary.out}/ompl.db")
    return 0
