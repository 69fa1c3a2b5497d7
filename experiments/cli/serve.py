"""`gateplan serve`: the planning service (HTTP API, jobs and a browser page) on uvicorn.

Binds 127.0.0.1 by default; any other address needs a token (`--token-file FILE`,
`$GATEPLAN_TOKEN` or `--token`; clients send `Authorization: Bearer TOKEN`). Every path is
resolved at start-up against the folder it starts in. The port is bound before anything is
printed: a busy one is one line and exit 2. No flag and no request can load planner plugins.
"""

from __future__ import annotations

import argparse
import ipaddress

HELP = "serve plans, trajectories and comparisons over HTTP, with a browser page"


def positive_float(text: str) -> float:
    v = float(text)
    if not v > 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text}")
    return v


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from experiments.cli.bench import positive_int

    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1; others need --token)",
    )
    parser.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    parser.add_argument(
        "--token",
        default=None,
        help="require `Authorization: Bearer TOKEN` on every /api request (visible in ps: "
        "prefer --token-file or $GATEPLAN_TOKEN); at least 16 characters, no whitespace",
    )
    parser.add_argument(
        "--token-file", metavar="FILE", default=None, help="read the token from FILE"
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=2,
        help="plan worker processes, and run processes per job (default 2)",
    )
    parser.add_argument(
        "--line-workers",
        type=positive_int,
        default=1,
        help="racing-line worker processes (time-optimal trajectories and jobs), apart from "
        "the plan workers so plans never wait behind them (default 1)",
    )
    parser.add_argument(
        "--jobs-dir",
        default="gateplan-jobs",
        metavar="DIR",
        help="where jobs are kept across restarts (default ./gateplan-jobs)",
    )
    parser.add_argument(
        "--max-iterations",
        type=positive_int,
        default=1_000_000,
        help="iteration budget cap per leg (default 1000000)",
    )
    parser.add_argument(
        "--max-time-limit",
        type=positive_float,
        default=10.0,
        metavar="S",
        help="time budget cap per leg (default 10 s)",
    )
    parser.add_argument(
        "--plan-timeout",
        type=positive_float,
        default=120.0,
        metavar="S",
        help="a plan request running longer gets 504 (default 120 s)",
    )
    parser.add_argument(
        "--queue",
        type=int,
        default=32,
        metavar="N",
        help="plan requests that may wait for a worker; more get 429",
    )
    parser.add_argument(
        "--executor",
        choices=("local", "dask"),
        default="local",
        help="how jobs run their runs, as `gateplan bench` (default local)",
    )
    parser.add_argument(
        "--scheduler", metavar="ADDRESS", help="Dask scheduler for jobs (default: a LocalCluster)"
    )


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def bind(host: str, port: int):
    """The listening socket, bound before any work (a busy port is one line, exit 2)."""
    import socket

    from planners.errors import InputError

    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as e:
        sock.close()
        why = "in use" if e.errno == 98 else (e.strerror or str(e))
        raise InputError(f"--port {port}: cannot listen on {host}:{port} ({why})") from None
    sock.listen(2048)
    sock.set_inheritable(True)
    return sock


def jobs_folder(text: str):
    """--jobs-dir resolved now (the job runners start in other folders), created if new."""
    from pathlib import Path

    from planners.errors import InputError

    path = Path(text).expanduser().resolve()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"--jobs-dir {text}: cannot create it ({e.strerror})") from None
    if not path.is_dir():
        raise InputError(f"--jobs-dir {text}: not a folder")
    return path


def quiet_body_alias_warning() -> None:
    """Silence pydantic's (>= 2.12) false `UnsupportedFieldAttributeWarning` on every request
    body FastAPI validates (the alias FastAPI gives a body parameter is applied; pydantic
    issue 12356): without this the operator's log opens with a library's warning that names
    our parameter. Only that warning, only in the server."""
    import warnings

    try:
        from pydantic.warnings import UnsupportedFieldAttributeWarning
    except ImportError:  # pydantic before 2.12 does not warn
        return
    warnings.filterwarnings(
        "ignore", message=r"The 'alias' attribute", category=UnsupportedFieldAttributeWarning
    )


def run(args: argparse.Namespace) -> int:
    from experiments.service.auth import resolve_token
    from planners.errors import InputError

    token = resolve_token(args.token, args.token_file)
    if not is_loopback(args.host) and not token:
        raise InputError(
            f"--host {args.host}: binding beyond this machine needs a token (--token-file "
            "FILE, $GATEPLAN_TOKEN or --token; clients send Authorization: Bearer TOKEN)"
        )
    if args.scheduler and args.executor != "dask":
        raise InputError("--scheduler needs --executor dask")
    if not 0 < args.port < 65536:
        raise InputError(f"--port: expected 1..65535, got {args.port}")
    jobs_dir = jobs_folder(args.jobs_dir)
    sock = bind(args.host, args.port)
    quiet_body_alias_warning()
    import uvicorn

    from experiments.service.app import ServiceOptions, create_app

    app = create_app(
        ServiceOptions(
            token=token,
            workers=args.workers,
            line_workers=args.line_workers,
            jobs_dir=str(jobs_dir),
            max_iterations=args.max_iterations,
            max_time_limit=args.max_time_limit,
            plan_timeout=args.plan_timeout,
            max_queue=max(0, args.queue),
            executor=args.executor,
            scheduler=args.scheduler,
        )
    )
    print(
        f"gateplan serve: http://{args.host}:{args.port}/ (API docs at /docs); jobs in {jobs_dir}",
        flush=True,
    )
    config = uvicorn.Config(
        app,
        host=args.host,
        port=args.port,
        log_level="warning",
        access_log=False,
        timeout_graceful_shutdown=5,  # open event streams must not hold a stop forever
    )
    uvicorn.Server(config).run(sockets=[sock])
    return 0
