"""`gateplan report DIR`: rebuild a sweep's report, OMPL logs and database from saved results."""

from __future__ import annotations

import argparse

HELP = "rebuild a benchmark report from saved results"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", help="a `gateplan bench` output folder")
    parser.add_argument("--no-database", action="store_true",
                        help="skip the OMPL logs and ompl.db")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from experiments.bench.report import build_report
    from planners.errors import InputError

    if not Path(args.dir).is_dir():
        raise InputError(f"{args.dir}: no such folder")
    if not args.no_database:
        from experiments.bench.ompl_log import write_database

        write_database(args.dir)
    md = build_report(args.dir)
    print(f"report: {md} and {Path(md).with_suffix('.html')}")
    return 0
