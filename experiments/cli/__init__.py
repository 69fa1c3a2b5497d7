"""The `gateplan` command line: one module per subcommand (`experiments/cli/<name>.py`).

Each command module has `HELP` (one line), `add_arguments(parser)` and `run(args) -> int`.
Modules are imported only when their command runs, so a slow import (PyBullet, Dask) costs
nothing elsewhere.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from planners.errors import FlightError, GateplanError, Interrupted, PlanningError

COMMANDS = {
    "validate": "check a track file and print its summary",
    "planners": "list the registered planners with their parameters",
    "plan": "plan a race path through the gates",
    "fly": "plan, build the trajectory and fly it in PyBullet",
    "race": "the main job: validate, plan, fly and report (default track if none given)",
    "bench": "run a benchmark sweep from a config file",
    "report": "rebuild a benchmark report from saved results",
    "arena": "open a sweep's OMPL benchmark database in Planner Arena (on 127.0.0.1)",
    "bench-collision": "measure the collision checkers' speed",
    "serve": "serve plans, trajectories and comparisons over HTTP, with a browser page",
}


# The one place errors become exit codes: 2 bad input or output, 3 planning failed, 4 the flight
# (or its trajectory) failed, 130 interrupted. The library's errors carry no codes.
EXIT_CODES: tuple[tuple[type[GateplanError], int], ...] = (
    (Interrupted, 130),
    (PlanningError, 3),
    (FlightError, 4),
    (GateplanError, 2),
)


def exit_code(error: GateplanError) -> int:
    return next(code for kind, code in EXIT_CODES if isinstance(error, kind))


def version() -> str:
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    try:
        return dist_version("gateplan")
    except PackageNotFoundError:
        return "unknown (not installed)"


class _Version(argparse.Action):
    """`--version`, with the installed version looked up only when asked (importlib.metadata
    costs ~30 ms that every other command would pay)."""

    def __init__(self, option_strings: list[str], dest: str, **kwargs: object) -> None:
        super().__init__(option_strings, dest, nargs=0, help="show the version and exit")

    def __call__(self, parser: argparse.ArgumentParser, *_: object) -> None:
        print(f"gateplan {version()}")  # on stdout, as argparse's own "version" action
        parser.exit()


def build_parser(wanted: str | None) -> tuple[argparse.ArgumentParser, dict]:
    """All commands appear in --help; only `wanted` gets its module imported and arguments."""
    parser = argparse.ArgumentParser(
        allow_abbrev=False, prog="gateplan", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules = {}
    for name, help_text in COMMANDS.items():
        sp = sub.add_parser(name, help=help_text, description=help_text, allow_abbrev=False)
        if name == wanted:
            mod = importlib.import_module(f"experiments.cli.{name.replace('-', '_')}")
            mod.add_arguments(sp)
            modules[name] = mod
    return parser, modules


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser, modules = build_parser(argv[0] if argv else None)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        code = int(modules[args.command].run(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return code
    except BrokenPipeError:
        # `gateplan plan | head`: the reader is gone. Quietly, as Python's docs recommend:
        # point stdout at devnull so the flush at exit does not raise a second time.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except GateplanError as e:
        for line in e.lines:
            print(f"gateplan {args.command}: {line}", file=sys.stderr)
        return exit_code(e)
    except KeyboardInterrupt:
        print(f"gateplan {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
