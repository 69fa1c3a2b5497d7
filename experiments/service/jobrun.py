"""`python -m experiments.service.jobrun JOB_DIR`: run one job's sweep with `gateplan bench`.

Started by the service (never by a request's content): it takes the job folder's lock (a second
runner of the same job waits, so no run is ever done twice), asks to be stopped if the server
dies (SIGTERM: the sweep stops cleanly and keeps what finished), then runs
`gateplan bench input/config.toml --out out [--resume] [--executor dask --scheduler A]`; its
exit code is the job's.
"""

from __future__ import annotations

import argparse
import ctypes
import fcntl
import os
import signal
import sys
import time


def _follow_parent(parent: int) -> None:
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the server died before we asked to follow it
        sys.exit(130)


def main() -> int:
    ap = argparse.ArgumentParser(allow_abbrev=False)
    ap.add_argument("folder")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--parent", type=int, default=os.getppid())
    ap.add_argument("--executor", choices=("local", "dask"), default="local")
    ap.add_argument("--scheduler", default=None)
    args = ap.parse_args()
    _follow_parent(args.parent)
    lock = open(os.path.join(args.folder, ".lock"), "w")  # noqa: SIM115 (held until exit)
    deadline = time.monotonic() + 60
    while True:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            break
        except BlockingIOError:
            if time.monotonic() > deadline:
                print("another runner still holds this job", file=sys.stderr)
                return 75
            time.sleep(0.2)
    from experiments.cli import main as cli

    out = os.path.join(args.folder, "out")
    argv = [
        "bench",
        os.path.join(args.folder, "input", "config.toml"),
        "--out",
        out,
        "--workers",
        str(args.workers),
        "--no-progress",
        "--executor",
        args.executor,
    ]
    if args.scheduler:
        argv += ["--scheduler", args.scheduler]
    if os.path.exists(os.path.join(out, "sweep.json")):
        argv.append("--resume")
    return cli(argv)


if __name__ == "__main__":
    sys.exit(main())
