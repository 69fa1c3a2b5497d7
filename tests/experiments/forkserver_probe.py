"""A forkserver child's target, importable without registering any planner."""

from __future__ import annotations

import os


def write_thread_count(path: str) -> None:
    """A forkserver child's target: how many threads its parent, the server, runs."""
    with open(path, "w") as f:
        f.write(str(len(os.listdir(f"/proc/{os.getppid()}/task"))))


def end_with(code: int) -> None:
    """A forkserver child's target: exit with `code`, or abort (SIGABRT) when it is -6."""
    if code == -6:
        os.abort()
    os._exit(code)
