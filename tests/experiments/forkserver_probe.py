"""A forkserver child's target, importable without registering any planner."""

from __future__ import annotations

import os


def write_thread_count(path: str) -> None:
    """A forkserver child's target: how many threads its parent, the server, runs."""
    with open(path, "w") as f:
        f.write(str(len(os.listdir(f"/proc/{os.getppid()}/task"))))
