"""gateplan's experiments: tracks, settings, races and flights (the library half), and the
applications built on them (``experiments.cli``, ``experiments.bench``, ``experiments.plots``,
the speed scripts ``experiments.bench_*``), which call only the library.

Tracks
    load_track(path_or_name) -> collision.Track    parsed and validated; shipped tracks by name
Races
    race(track, settings=None, **plan) -> RaceResult   plan -> trajectory -> flight, one call
    fly(trajectory, track, settings=None, **flight) -> FlightResult   PyBullet
    RaceResult, FlightResult                       frozen dataclasses with ``to_dict()``
Settings (pydantic models, JSON schema; each beside its stage, composed in
``experiments.settings``)
    PlanSettings, TrajectorySettings, FlightSettings, RaceSettings, RunConfig, SweepSettings,
    SweepConfig
Errors (``planners.errors``, the one module)
    GateplanError, InputError, TrackError, ConfigError, UnknownPlanner, OutputError,
    PlanningError, FlightError, Interrupted

Names load on first use, so ``import experiments`` does not start PyBullet.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from collision.lazy import lazy_attributes
from planners.errors import *  # noqa: F403 (the library's error types, all re-exported)
from planners.errors import __all__ as _ERRORS

if TYPE_CHECKING:  # what IDEs and type checkers see; loaded lazily at run time
    from experiments.flight.fly import FlightResult
    from experiments.flight.fly import fly_trajectory as fly
    from experiments.flight.settings import FlightSettings
    from experiments.pipeline import RaceResult, race
    from experiments.settings import RaceSettings, RunConfig, SweepConfig, SweepSettings
    from experiments.tracks import load_track
    from planners.motion.settings import TrajectorySettings
    from planners.settings import PlanSettings

_LAZY = {
    "load_track": ("experiments.tracks", "load_track"),
    "race": ("experiments.pipeline", "race"),
    "RaceResult": ("experiments.pipeline", "RaceResult"),
    "fly": ("experiments.flight.fly", "fly_trajectory"),
    "FlightResult": ("experiments.flight.fly", "FlightResult"),
    "PlanSettings": ("planners.settings", "PlanSettings"),
    "TrajectorySettings": ("planners.motion.settings", "TrajectorySettings"),
    "FlightSettings": ("experiments.flight.settings", "FlightSettings"),
    **{
        name: ("experiments.settings", name)
        for name in (
            "RaceSettings",
            "RunConfig",
            "SweepSettings",
            "SweepConfig",
        )
    },
}

__all__ = [*_ERRORS, *_LAZY]


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, _ERRORS)
