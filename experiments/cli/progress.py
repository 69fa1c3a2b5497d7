"""A live line on stderr while a plan runs, so a long plan is not a silent one.

The planners report nothing until a leg is done, so the bar shows the time spent so far (and,
under a time budget, how much of the most it can take: legs x time limit). It goes on over the
trajectory stage (`next_stage`: the racing line can take seconds, `--refine` minutes). It is
drawn only when stderr is a terminal, or when asked for (`--progress`), and never on stdout.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from typing import TextIO


def add_progress_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--progress",
        action="store_true",
        default=None,
        help="show the planning time bar on stderr even when it is not a "
        "terminal (on a terminal it is shown anyway)",
    )


def wanted(args: argparse.Namespace, stream: TextIO | None = None) -> bool:
    stream = stream or sys.stderr
    return bool(getattr(args, "progress", None)) or stream.isatty()


class PlanProgress:
    """`with PlanProgress(on, legs, time_limit): plan(...)` ticks a tqdm bar 5 times a second
    from a thread; `stop()` (or leaving the block) closes it before the stage line prints."""

    def __init__(
        self,
        enabled: bool,
        legs: int,
        time_limit: float | None = None,
        stream: TextIO | None = None,
        interval: float = 0.2,
    ) -> None:
        self.enabled = enabled
        self.total = legs * time_limit if time_limit else None
        self.legs = legs
        self.desc = f"planning {legs} legs"
        self.stream = stream or sys.stderr
        self.interval = interval
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._bar = None

    def __enter__(self) -> PlanProgress:
        if not self.enabled:
            return self
        from tqdm import tqdm

        self._bar = tqdm(
            total=self.total,
            desc=self.desc,
            unit="s",
            file=self.stream,
            leave=False,
            dynamic_ncols=True,
            bar_format="{desc}: {n:.1f} s"
            if self.total is None
            else "{desc}: {percentage:3.0f}%|{bar}| {n:.1f} of at most {total:.1f} s",
        )
        self._t0 = time.perf_counter()
        self._thread = threading.Thread(target=self._tick, name="gateplan-progress", daemon=True)
        self._thread.start()
        return self

    def _tick(self) -> None:
        while not self._stop.wait(self.interval):
            elapsed = time.perf_counter() - self._t0
            bar = self._bar
            bar.n = min(elapsed, self.total) if self.total else elapsed
            bar.refresh()

    def next_stage(self, desc: str, total: float | None = None) -> None:
        """Close this stage's bar and time the next one (`desc`, at most `total` seconds when
        it is bounded); call it once the stage's own line is printed."""
        if not self.enabled:
            return
        self.stop()
        self.desc, self.total = desc, total
        self._stop = threading.Event()
        self.__enter__()

    def stop(self) -> None:
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._thread = None
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __exit__(self, *exc) -> None:
        self.stop()
