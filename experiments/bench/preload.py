"""Imported once by the sweep's forkserver (`isolation.PRELOAD`): load the compiled code and
OMPL's first set-up there, so every run forked from it inherits them.

Each run still plans its own throw-away leg before its clock starts (`planners.warmup`): this
only makes that warm-up cheap (a few milliseconds instead of ~0.1 s per run on a loaded 2-core
machine), which shortens a sweep; it changes no run's result (every leg re-seeds). The
process-wide "already warm" set is emptied afterwards, so a run never skips its own warm-up.
Any failure here is ignored: the runs then warm up in full.
"""

from __future__ import annotations


def _warm() -> None:
    try:
        from collision import World
        from experiments.tracks import default_track_path, load_track
        from planners import warmup
        from planners.race import plan_race

        track = load_track(default_track_path())
        world = World.from_track(track)
        for name in ("biased-rrtstar", "ompl-rrtconnect"):
            plan_race(track, name, seed=1, iterations=50, world=world)
        warmup.forget()
    except Exception:  # the forkserver must start whatever happens; runs warm up in full
        pass


_warm()
