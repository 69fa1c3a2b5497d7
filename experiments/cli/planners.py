"""`gateplan planners`: the registered planners, their parameters (default and range) and
one-line descriptions."""

from __future__ import annotations

import argparse

HELP = "list the registered planners with their parameters"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--all", action="store_true", help="also list unavailable planners")


def _fmt(v) -> str:
    return str(v).lower() if isinstance(v, bool) else str(v)


def _param(name: str, p) -> str:
    lo = f"{p.ge:g}<=" if p.ge is not None else f"{p.gt:g}<" if p.gt is not None else ""
    hi = f"<={p.le:g}" if p.le is not None else f"<{p.lt:g}" if p.lt is not None else ""
    bounds = f" [{lo}x{hi}]" if lo or hi else ""
    return f"{name}={_fmt(p.default)}{bounds}"


def run(args: argparse.Namespace) -> int:
    from planners.registry import all_planners

    for spec in all_planners():
        if not spec.available:
            if args.all:
                print(f"{spec.name:22s} unavailable: {spec.reason}")
            continue
        params = ", ".join(_param(k, p) for k, p in spec.params.items()) or "(none)"
        print(f"{spec.name:22s} {spec.description}")
        print(f"{'':22s}   {params}")
        if spec.time_dependent:
            print(f"{'':22s}   time-dependent: {spec.time_dependent}")
    return 0
