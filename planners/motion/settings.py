"""The trajectory stage's settings: how a race path becomes a time-parameterised trajectory.

Built on the settings base of `planners.settings` (strict types, bounds, one-line errors); the
flight's settings (`experiments.flight.settings.FlightSettings`) extend these.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from planners.settings import Settings

__all__ = ["TrajectorySettings", "TrajectoryMethod", "V_MAX", "A_MAX", "DEFAULT_MAX_SPACING"]

DEFAULT_MAX_SPACING = 0.3  # metres between densified waypoints (the seed's value)
V_MAX, A_MAX = 4.0, 8.0  # m/s, m/s^2: the one default speed and acceleration limit
# The ways a race path becomes a trajectory; a new method adds its name here and a branch in
# `planners.motion.trajectory.build_trajectory`.
TrajectoryMethod = Literal["spline", "time-optimal"]  # time-optimal: planners.motion.racing_line


class TrajectorySettings(Settings):
    """How a race path becomes a time-parameterised trajectory."""

    method: TrajectoryMethod = "spline"
    v_max: float = Field(V_MAX, ge=0.05, le=50.0, description="speed limit, m/s")
    a_max: float = Field(
        A_MAX, ge=0.01, le=500.0, description="acceleration limit incl. centripetal, m/s^2"
    )
    max_spacing: float = Field(
        DEFAULT_MAX_SPACING, ge=0.001, le=10.0, description="longest gap between waypoints, m"
    )
    scaling: Literal["optimal", "gain"] = Field(
        "optimal", description="time-optimal under the limits, or the seed's fixed gain"
    )
    gain: float = Field(1.0, ge=0.05, le=50.0, description="path speed of `scaling = gain`, m/s")
    refine: bool = Field(
        False,
        description="time-optimal only: go on from the compiled line with the CasADi/IPOPT "
        "solve (the offline reference: seconds to minutes)",
    )
    jerk_max: float | None = Field(
        None,
        gt=0.0,
        le=100_000.0,
        description="time-optimal only: the racing line's jerk limit, m/s^3 (default 10 x a_max)",
    )

    @property
    def trajectory(self) -> TrajectorySettings:
        """Only the trajectory fields (subclasses carry more)."""
        return TrajectorySettings(**{k: getattr(self, k) for k in TrajectorySettings.model_fields})
