"""The `gateplan` command line: one module per subcommand under `experiments.cli` (experiments/cli/<name>.py).

Each command module has `HELP` (one line), `add_arguments(parser)` and `run(args) -> int`.
Modules are imported only when their command runs, so a slow import (PyBullet, Dask) costs
nothing elsewhere.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from experiments.errors import UserError
from planners.errors import FlightError, GateplanError, Interrupted, PlanningError

# Exit codes of the library's errors (input and output problems: 2)
EXIT_CODES = ((PlanningError, 3), (FlightError, 4), (Interrupted, 130), (GateplanError, 2))

COMMANDS = {
    "validate": "check a track file and print its summary",
    "planners": "list the registered planners with their parameters",
    "plan": "plan a race path through the gates",
    "fly": "plan, build the trajectory and fly it in PyBullet",
    "race": "the main job: validate, plan, fly and report (default track if none given)",
    "bench": "run a benchmark sweep from a config file",
    "report": "rebuild a benchmark report from saved results",
    "bench-collision": "measure the collision checkers' speed",
}


def build_parser(wanted: str | None) -> tuple[argparse.ArgumentParser, dict]:
    """All commands appear in --help; only `wanted` gets its module imported and arguments."""
    parser = argparse.ArgumentParser(prog="gateplan", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules = {}
    for name, help_text in COMMANDS.items():
        sp = sub.add_parser(name, help=help_text, description=help_text)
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
    except (UserError, GateplanError) as e:
        for line in e.lines:
            print(f"gateplan {args.command}: {line}", file=sys.stderr)
        if isinstance(e, UserError):
            return e.exit_code
        return next(code for kind, code in EXIT_CODES if isinstance(e, kind))
    except KeyboardInterrupt:
        print(f"gateplan {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
