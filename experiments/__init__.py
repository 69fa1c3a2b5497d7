"""gateplan's experiments: tracks, settings, races and flights (the library half), and the
applications built on them (``experiments.cli``, ``experiments.bench``, ``experiments.plots``,
the speed scripts ``experiments.bench_*``), which call only the library.

Tracks
    load_track(path_or_name) -> collision.Track    parsed and validated; shipped tracks by name
Races
    race(track, settings=None, **plan) -> RaceResult   plan -> trajectory -> flight, one call
    fly(trajectory, track, settings=None, **flight) -> FlightResult   PyBullet
    RaceResult, FlightResult                       frozen dataclasses with ``to_dict()``
Settings (``experiments.settings``: pydantic models, JSON schema)
    PlanSettings, TrajectorySettings, FlightSettings, RaceSettings, RunConfig, SweepSettings,
    SweepConfig
Errors (``planners.errors``, the one module)
    GateplanError, InputError, TrackError, ConfigError, UnknownPlanner, OutputError,
    PlanningError, FlightError, Interrupted

Names load on first use, so ``import experiments`` does not start PyBullet.
"""

from __future__ import annotations

import importlib
from typing import Any

from planners.errors import *  # noqa: F403 (the library's error types, all re-exported)
from planners.errors import __all__ as _ERRORS

_LAZY = {
    "load_track": ("experiments.tracks", "load_track"),
    "race": ("experiments.pipeline", "race"),
    "RaceResult": ("experiments.pipeline", "RaceResult"),
    "fly": ("experiments.flight.fly", "fly_trajectory"),
    "FlightResult": ("experiments.flight.fly", "FlightResult"),
    **{
        name: ("experiments.settings", name)
        for name in (
            "PlanSettings",
            "TrajectorySettings",
            "FlightSettings",
            "RaceSettings",
            "RunConfig",
            "SweepSettings",
            "SweepConfig",
        )
    },
}

__all__ = [*_ERRORS, *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'experiments' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
