"""The racing line's limits this vehicle can fly, light to import (no simulator, no pandas):
the race pipeline and the build hook's warm-up ask for them before any flight."""

from __future__ import annotations

import math

from experiments.flight.control import MAX_TILT
from experiments.flight.model import QuadParams, load_params
from planners.motion.racing_types import RacingOptions

THRUST_HEADROOM = 0.85  # of full thrust the racing line may ask for (the rest: feedback)
TILT_HEADROOM = math.radians(10.0)  # below the position loop's lean limit


def racing_options(params: QuadParams | None = None, **overrides) -> RacingOptions:
    """The racing line's limits this vehicle can fly: collective thrust and lean, with headroom
    left for the feedback (the position loop caps lean at `control.MAX_TILT`)."""
    p = params or load_params()
    return RacingOptions(
        **{
            "thrust_accel_max": THRUST_HEADROOM * p.max_thrust / p.mass,
            "max_tilt": MAX_TILT - TILT_HEADROOM,
            **overrides,
        }
    )
