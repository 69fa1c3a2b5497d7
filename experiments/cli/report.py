"""`gateplan report DIR`: rebuild a sweep's report, OMPL logs and database from saved results."""

from __future__ import annotations

import argparse

HELP = "rebuild a benchmark report from saved results"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", help="a `gateplan bench` output folder")
    parser.add_argument("--no-database", action="store_true", help="skip the OMPL logs and ompl.db")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from experiments.bench.report import build_report
    from experiments.bench.storage import LOCK_FILE, SWEEP_FILE
    from experiments.outputs import FolderLock
    from planners.errors import InputError

    d = Path(args.dir)
    if not d.is_dir():
        raise InputError(f"{args.dir}: no such folder")
    if not any((d / n).exists() for n in (SWEEP_FILE, "runs.parquet", "runs.d")):
        raise InputError(
            f"{args.dir}: not a sweep folder (no {SWEEP_FILE}, runs.parquet or "
            "runs.d/): nothing written"
        )
    with FolderLock(args.dir, LOCK_FILE):  # not while a sweep is writing the same files
        if not args.no_database:
            from experiments.bench.ompl_log import write_database

            write_database(args.dir)
        md = build_report(args.dir)
    print(f"report: {md} and {Path(md).with_suffix('.html')}")
    return 0
