"""The PyBullet flight: the project's Crazyflie model, geometric control, detection, video."""

from experiments.flight.fly import (
    FlightResult,
    flight_to_dict,
    fly_plan,
    fly_trajectory,
    racing_options,
)
from experiments.settings import FlightSettings

__all__ = [
    "FlightResult",
    "FlightSettings",
    "flight_to_dict",
    "fly_plan",
    "fly_trajectory",
    "racing_options",
]
