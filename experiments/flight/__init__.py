"""The flight: the project's Crazyflie in PyBullet (or lsy's crazyflow), control, detection, video.

    settings            FlightSettings: the stage's settings (light: no simulator loaded)
    fly                 fly_plan / fly_trajectory -> FlightResult; flight_to_dict; the one judge
    crazyflow_flight    the same trajectory in crazyflow, in a child process (optional extra)
    sim, model, control, schedule, detect, sensing, video: the PyBullet pieces

Names are loaded on first use, so importing `experiments.flight.settings` loads no simulator.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from collision.lazy import lazy_attributes

if TYPE_CHECKING:  # what IDEs and type checkers see; loaded lazily at run time
    from experiments.flight.fly import (
        FlightResult,
        flight_to_dict,
        fly_plan,
        fly_trajectory,
    )
    from experiments.flight.limits import racing_options
    from experiments.flight.settings import FlightSettings

_LAZY = {
    "FlightResult": "experiments.flight.fly",
    "flight_to_dict": "experiments.flight.fly",
    "fly_plan": "experiments.flight.fly",
    "fly_trajectory": "experiments.flight.fly",
    "racing_options": "experiments.flight.limits",
    "FlightSettings": "experiments.flight.settings",
}

__all__ = [
    "FlightResult",
    "flight_to_dict",
    "fly_plan",
    "fly_trajectory",
    "racing_options",
    "FlightSettings",
]


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY)
