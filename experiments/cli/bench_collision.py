"""`gateplan bench-collision`: the collision checkers' speed (same code as the bench module)."""

from __future__ import annotations

import argparse

HELP = "measure the collision checkers' speed"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from experiments.perf.collision import add_arguments as add

    add(parser)


def run(args: argparse.Namespace) -> int:
    from experiments.perf.collision import run as bench

    return bench(args)
