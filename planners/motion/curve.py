"""The trajectory the flight flies: a curve and its time map, evaluated at any instant.

One plain value for every way a race path becomes motion (`planners.motion.trajectory`'s spline,
`planners.motion.racing_line`'s time-optimal line, whose curve is parameterised by time itself), so
the flight and the reports never ask which method made it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import PPoly

from planners.motion.spline import PathCurve

__all__ = ["Setpoint", "Trajectory"]


@dataclass(frozen=True)
class Setpoint:
    """The content of a full-state setpoint at one instant."""

    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    yaw: float


@dataclass(frozen=True)
class Trajectory:
    """A plain value: evaluate at any t in [0, duration] (clamped outside)."""

    curve: PathCurve
    time_map: PPoly  # u(t)
    duration: float
    length: float
    yaw: float
    scaling: str
    v_max: float
    a_max: float
    gain: float
    max_spacing: float
    min_clearance_m: float
    nearest_part: str
    refinements: int
    polyline_legs: tuple[str, ...]  # legs flown along their polyline (stop at every corner)
    gate_ids: tuple[int, ...]
    gate_times: tuple[float, ...]  # when the trajectory crosses each gate centre, in race order
    method: str = "spline"  # or "time-optimal" (planners.motion.racing_line)
    info: dict | None = field(default=None, compare=False)  # the method's record (status, ...)
    _d1: PPoly = field(repr=False, compare=False, default=None)
    _d2: PPoly = field(repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_d1", self.time_map.derivative(1))
        object.__setattr__(self, "_d2", self.time_map.derivative(2))

    def states(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised (pos, vel, acc), each (N, 3), at times `t`."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        u = np.clip(self.time_map(t), 0.0, self.curve.length_u)
        ud, udd = self._d1(t), self._d2(t)
        d1, d2 = self.curve(u, 1), self.curve(u, 2)
        pos = self.curve(u)
        vel = d1 * ud[:, None]
        acc = d2 * (ud**2)[:, None] + d1 * udd[:, None]
        return pos, vel, acc

    def evaluate(self, t: float) -> Setpoint:
        pos, vel, acc = self.states(t)
        return Setpoint(pos[0], vel[0], acc[0], self.yaw)

    @property
    def start(self) -> np.ndarray:
        return self.curve(0.0)

    @property
    def end(self) -> np.ndarray:
        return self.curve(self.curve.length_u)

    @property
    def lap_duration(self) -> float:
        """Planned time from the start to crossing the last gate."""
        return self.gate_times[-1] if self.gate_times else self.duration

    def to_dict(self) -> dict:
        """The trajectory's figures (not the curve itself)."""
        return {
            "scaling": self.scaling,
            "v_max": self.v_max,
            "a_max": self.a_max,
            "gain": self.gain,
            "max_spacing": self.max_spacing,
            "duration_s": self.duration,
            "lap_duration_s": self.lap_duration,
            "length_m": self.length,
            "min_clearance_m": self.min_clearance_m,
            "nearest_part": self.nearest_part,
            "refinements": self.refinements,
            "polyline_legs": list(self.polyline_legs),
            "gate_ids": list(self.gate_ids),
            "gate_times_s": list(self.gate_times),
        }
