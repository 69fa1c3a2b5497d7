"""Setting up a run's own process: ignore Ctrl-C (the parent handles it), follow the parent's
death, no core files, output to the run's log. Used by `isolation` and by `worker`'s main."""

from __future__ import annotations

import ctypes
import os
import resource
import signal
import sys


def set_parent_death_signal() -> None:
    """Linux: have the kernel kill this process if its parent dies (no orphans after Ctrl-C
    or a killed scheduler). Elsewhere a no-op."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return


def child_setup(log_path: str | None) -> None:
    """In the run's own process: the parent handles Ctrl-C; output goes to the run's log."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    set_parent_death_signal()
    try:  # a crashing planner is data, not a core file in the user's folder
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    except (ValueError, OSError):
        pass
    if os.getppid() == 1:  # the parent died before we asked to follow it
        os._exit(1)
    if log_path:
        sys.stdout.flush()
        sys.stderr.flush()
        fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.close(fd)
