"""The PyBullet flight: the project's Crazyflie model, geometric control, detection, video."""

from experiments.flight.fly import (
    FlightResult,
    FlightSettings,
    flight_to_dict,
    fly_plan,
    fly_trajectory,
    racing_options,
)

__all__ = ["FlightResult", "FlightSettings", "flight_to_dict", "fly_plan", "fly_trajectory",
           "racing_options"]
