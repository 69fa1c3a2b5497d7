"""Motion: what turns a planned race path into the trajectory the flight flies.

The pipeline, in its modules:
    spline              the race path as a smooth curve (cubic per leg, straight through gates)
    timescale           time along the curve under v_max and a_max (or the seed's fixed gain)
    trajectory          build_trajectory(plan, world, settings) -> Trajectory, verified
    curve               Trajectory and Setpoint: the plain value the flight evaluates
    clearance, corridor exact distances to parts; free-space halfspaces for the racing line
    racing_*            the racing line (`--trajectory time-optimal`): racing_fast (compiled
                        point-mass segments), racing_line (shaped, verified, repaired),
                        racing_refine / racing_nlp (the CasADi `--refine`), racing_types
    settings            TrajectorySettings: the stage's settings, beside the stage

Names are loaded on first use, so ``import planners.motion`` stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from collision.lazy import lazy_attributes

if TYPE_CHECKING:  # what IDEs and type checkers see; loaded lazily at run time
    from planners.motion.curve import Setpoint, Trajectory
    from planners.motion.settings import TrajectorySettings
    from planners.motion.spline import PathCurve
    from planners.motion.trajectory import TrajectoryError, build_trajectory, fit_trajectory

_LAZY = {
    "build_trajectory": "planners.motion.trajectory",
    "fit_trajectory": "planners.motion.trajectory",
    "TrajectoryError": "planners.motion.trajectory",
    "Trajectory": "planners.motion.curve",
    "Setpoint": "planners.motion.curve",
    "PathCurve": "planners.motion.spline",
    "TrajectorySettings": "planners.motion.settings",
}

__all__ = [
    "build_trajectory",
    "fit_trajectory",
    "TrajectoryError",
    "Trajectory",
    "Setpoint",
    "PathCurve",
    "TrajectorySettings",
]


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY)
