"""`warm()`: compile, or load from numba's cache, everything a default `gateplan race` compiles.

One warm-up for the two places that pay the compile once for everyone after them: the build
hook (`experiments.build_hook`, so the wheel ships the cache and the first race after `pip
install .` loads it) and the test suite's `pytest_configure` (before xdist starts its workers).
It plans and times the default track as `gateplan race` does, without flying (no PyBullet).

`python -m experiments.warm` warms and prints how many of the project's functions numba
compiled (0 when the cache held them all).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np


def warm() -> None:
    """The default race up to its trajectory (the spline and the compiled racing line), a
    budgeted plan with `simplify`, and every `World` query (track validation, clearance,
    OMPL's checkers)."""
    from collision.world import World
    from experiments.pipeline import race
    from experiments.tracks import default_track_path, load_track

    track = load_track(default_track_path())
    world = World.from_track(track)  # the world race() plans on (the default uncertainty)
    race(track, world=world, until="trajectory")  # the planner's own stopping rule
    from experiments.flight.settings import FlightSettings
    from experiments.settings import RaceSettings

    line = RaceSettings(flight=FlightSettings(method="time-optimal"))  # the compiled racing line
    race(track, line, world=world, until="trajectory")
    race(track, world=world, until="plan", iterations=50, simplify=True)
    a, b = np.zeros((2, 3)), np.ones((2, 3))
    world.segments_collide(a, b)
    world.segments_hit_parts(a, b)
    world.points_collide(a)
    world.segment_collides((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    world.point_collides((0.0, 0.0, 0.0))


@contextmanager
def compile_log() -> Iterator[list[str]]:
    """The project's functions numba compiles (rather than loads from its cache) in the block,
    as `module.qualname`, one entry per compiled signature."""
    from numba.core import event

    from collision.numba_cache import PACKAGES

    names: list[str] = []

    class Listener(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            fn = ev.data["dispatcher"].py_func
            if fn.__module__.split(".")[0] in PACKAGES:
                names.append(f"{fn.__module__}.{fn.__qualname__}")

        def on_end(self, ev: event.Event) -> None:
            pass

    with event.install_listener("numba:compile", Listener()):
        yield names


def main() -> int:
    t0 = time.perf_counter()
    with compile_log() as names:
        warm()
    print(
        f"warm: {len(names)} of the project's functions compiled ({len(set(names))} distinct), "
        f"{time.perf_counter() - t0:.1f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
