"""`gateplan planners`: the registered planners, their defaults and one-line descriptions."""

from __future__ import annotations

import argparse

HELP = "list the registered planners with their parameters"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--all", action="store_true", help="also list unavailable planners")


def _fmt(v) -> str:
    return str(v).lower() if isinstance(v, bool) else str(v)


def run(args: argparse.Namespace) -> int:
    from planners.registry import all_planners

    for spec in all_planners():
        if not spec.available:
            if args.all:
                print(f"{spec.name:22s} unavailable: {spec.reason}")
            continue
        params = ", ".join(f"{k}={_fmt(v)}" for k, v in spec.defaults.items()) or "(none)"
        print(f"{spec.name:22s} {spec.description}")
        print(f"{'':22s}   {params}")
    return 0
