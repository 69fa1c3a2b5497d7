"""A racing line as a `Trajectory`: the one record both the compiled line and the CasADi
refinement hand on (sampled once here for its length and clearance), so the two read the same."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PPoly

from collision.world import World
from planners.motion.clearance import nearest_approach
from planners.motion.curve import Trajectory
from planners.motion.racing_types import METHOD
from planners.motion.spline import PathCurve


def as_trajectory(
    curve: PathCurve,
    duration: float,
    pts: np.ndarray,
    world: World,
    track,
    limits: tuple[float, float, float],
    max_spacing: float,
    repairs: int,
    gate_times: tuple[float, ...],
) -> Trajectory:
    """The line `curve` over `duration` s (already in time: its time map is the identity), with
    `pts` its dense samples; `limits` are (v_max, a_max, the spline's gain, unused by the line
    but kept so the record reads the same)."""
    v_max, a_max, gain = limits
    clearance, part, _ = nearest_approach(pts, world.parts)
    return Trajectory(
        curve=curve,
        time_map=PPoly(np.array([[1.0], [0.0]]), np.array([0.0, duration])),
        duration=duration,
        length=float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()),
        yaw=float(track.start_yaw),
        scaling=METHOD,
        v_max=v_max,
        a_max=a_max,
        gain=gain,
        max_spacing=max_spacing,
        min_clearance_m=clearance,
        nearest_part=part,
        refinements=repairs,
        polyline_legs=(),
        gate_ids=tuple(track.order),
        gate_times=gate_times,
        method=METHOD,
    )
