"""`gateplan arena DIR|ompl.db [--port 8888]`: the real Planner Arena on a sweep's database.

Planner Arena (`plannerarena` on PyPI, OMPL's own viewer: overall performance box plots,
progress curves, regression) is a Shiny app that reads one database named by its `DATABASE`
environment variable when it is imported. This command checks the database first (a missing
one, or a SQLite file that is not an OMPL benchmark database, is one line), then serves the app
with uvicorn on 127.0.0.1 only and prints the URL. It is an optional extra:
`pip install 'gateplan[arena]'`.
"""

from __future__ import annotations

import argparse
import errno
import os
import socket
import sqlite3
from pathlib import Path

HELP = "open a sweep's OMPL benchmark database in Planner Arena (on 127.0.0.1)"
HOST = "127.0.0.1"
DEFAULT_PORT = 8888
ARENA_TABLES = ("experiments", "plannerConfigs", "runs", "progress")  # what the Arena reads
INSTALL_HINT = "Planner Arena is not installed; get it with: pip install 'gateplan[arena]'"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "target", metavar="DIR|ompl.db", help="a `gateplan bench` folder or its ompl.db"
    )
    parser.add_argument(
        "--port", type=int, default=DEFAULT_PORT, help=f"port on {HOST} (default {DEFAULT_PORT})"
    )


def database_path(target: str) -> Path:
    """The OMPL benchmark database of `target` (a sweep folder or the file itself), checked."""
    from planners.errors import InputError

    p = Path(target)
    if p.is_dir():
        db = p / "ompl.db"
        if not db.is_file():
            raise InputError(
                f"{target}: no ompl.db in this folder (a `gateplan bench` folder has one; "
                f"`gateplan report {target}` rebuilds it)"
            )
    elif p.is_file():
        db = p
    else:
        raise InputError(f"{target}: no such folder or database")
    check_database(db, target)
    return db.resolve()


def check_database(db: Path, label: str) -> None:
    """One line unless `db` is a SQLite file holding the tables Planner Arena reads."""
    from planners.errors import InputError

    try:
        with open(db, "rb") as f:
            magic = f.read(16)
    except OSError as e:
        raise InputError(f"{label}: cannot read ({e.strerror})") from None
    if magic != b"SQLite format 3\x00":
        raise InputError(f"{label}: not a SQLite database (expected an OMPL benchmark ompl.db)")
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
        try:
            names = {r[0] for r in con.execute("SELECT name FROM sqlite_master")}
        finally:
            con.close()
    except sqlite3.Error as e:
        raise InputError(f"{label}: unreadable SQLite database ({e})") from None
    missing = [t for t in ARENA_TABLES if t not in names]
    if missing:
        raise InputError(
            f"{label}: not an OMPL benchmark database (no {', '.join(missing)} table); "
            "`gateplan bench` writes one as ompl.db"
        )


def check_port(port: int) -> None:
    """One line when the port is out of range or taken (checked by binding it, then freed)."""
    from planners.errors import InputError

    if not 1 <= port <= 65535:
        raise InputError(f"--port: expected 1..65535, got {port}")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((HOST, port))
        except OSError as e:
            why = "in use" if e.errno == errno.EADDRINUSE else (e.strerror or str(e))
            raise InputError(f"--port {port}: {why} on {HOST}; choose another --port") from None


def run(args: argparse.Namespace) -> int:
    from planners.errors import InputError

    db = database_path(args.target)
    check_port(args.port)
    try:
        import uvicorn
        from shiny import App  # noqa: F401  (Planner Arena is a Shiny app)
    except ImportError:
        raise InputError(INSTALL_HINT) from None
    os.environ["DATABASE"] = str(db)  # read by plannerarena.app when it is imported
    try:
        from plannerarena.app import app
    except ImportError:
        raise InputError(INSTALL_HINT) from None
    print(
        f"Planner Arena: http://{HOST}:{args.port}/  (database {db}; Ctrl-C stops it)", flush=True
    )
    uvicorn.run(app, host=HOST, port=args.port, log_level="warning")
    return 0
