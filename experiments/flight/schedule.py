"""The flight's command sequence, as in the course: takeoff, full-state tracking, land.

Each command is a function of time returning a full-state setpoint (pos, vel, acc, yaw);
takeoff and land move along minimum-jerk (quintic) profiles, like the Crazyflie firmware's
high-level commander. A `Schedule` strings the phases together on one clock.

A trajectory that starts on the ground (`from_ground`, lsy's start: the takeoff is part of the
line) is flown from the first control step, with no takeoff phase; the drone's own start (a
true track's start pose differs from the nominal one the line was planned from) is joined to
it by an offset that fades out over `GROUND_JOIN_S`, with continuous position, velocity and
acceleration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.motion.trajectory import Trajectory
from planners.replan import smoothstep

Ref = tuple[np.ndarray, np.ndarray, np.ndarray, float]
GROUND_HEIGHT = 0.05  # m: a trajectory starting this near the start's height starts on the ground
GROUND_JOIN_S = 0.5  # s over which the drone's start offset from the line's start fades out


def min_jerk(a: np.ndarray, b: np.ndarray, duration: float, t: float) -> tuple:
    """Rest-to-rest quintic from a to b: (pos, vel, acc) at t."""
    tau = min(max(t / duration, 0.0), 1.0)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration
    dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / duration**2
    d = b - a
    return a + s * d, ds * d, dds * d


def on_ground(start: np.ndarray, traj_start: np.ndarray) -> bool:
    """Does a trajectory starting at `traj_start` start on the ground at `start` (no separate
    takeoff)?"""
    return abs(float(traj_start[2]) - float(start[2])) <= GROUND_HEIGHT


@dataclass(frozen=True)
class Phase:
    name: str  # "takeoff", "hover", "track", "hold", "land", "off"
    start: float
    duration: float

    @property
    def end(self) -> float:
        return self.start + self.duration


class Schedule:
    """takeoff(height, duration) -> hover -> track -> hold -> land(height, duration) -> off."""

    def __init__(
        self,
        start: np.ndarray,
        traj: Trajectory,
        *,
        takeoff_duration: float,
        hover: float,
        hold: float,
        land_height: float,
        land_duration: float,
        off: float,
    ) -> None:
        self.start = np.asarray(start, dtype=float)
        self.top = traj.start
        self._land_height = land_height
        self.from_ground = on_ground(self.start, traj.start)
        self.offset = self.start - np.asarray(traj.start, dtype=float)
        self._durations = {
            "takeoff": 0.0 if self.from_ground else takeoff_duration,
            "hover": hover,
            "hold": hold,
            "land": land_duration,
            "off": off,
        }
        self.set_trajectory(traj)

    @classmethod
    def from_settings(cls, start, traj: Trajectory, s) -> Schedule:
        """The schedule a flight's `FlightSettings` `s` asks for (both simulators build theirs
        here, so their phases agree)."""
        return cls(
            start,
            traj,
            takeoff_duration=s.takeoff_duration,
            hover=s.hover_s,
            hold=s.hold_s,
            land_height=s.land_height,
            land_duration=s.land_duration,
            off=s.off_s,
        )

    def set_trajectory(self, traj) -> None:
        """Fly `traj` in the track phase (a replan in flight: same start, new duration)."""
        self.traj = traj
        self.end = traj.end
        self.ground = np.array([self.end[0], self.end[1], self._land_height])
        phases, t = [], 0.0
        for name in ("takeoff", "hover", "track", "hold", "land", "off"):
            dur = traj.duration if name == "track" else self._durations[name]
            phases.append(Phase(name, t, dur))
            t += dur
        self.phases = tuple(phases)
        self.duration = t

    def phase(self, name: str) -> Phase:
        return next(ph for ph in self.phases if ph.name == name)

    def phase_at(self, t: float) -> Phase:
        for ph in self.phases:
            if t < ph.end:
                return ph
        return self.phases[-1]

    def reference(self, t: float) -> tuple[str, Ref]:
        ph = self.phase_at(t)
        local = t - ph.start
        zero = np.zeros(3)
        yaw = self.traj.yaw
        if ph.name == "takeoff":
            pos, vel, acc = min_jerk(self.start, self.top, ph.duration, local)
        elif ph.name == "hover":
            pos, vel, acc = self.top, zero, zero
        elif ph.name == "track":
            sp = self.traj.evaluate(local)
            pos, vel, acc, yaw = sp.pos, sp.vel, sp.acc, sp.yaw
            if self.from_ground and local < GROUND_JOIN_S:
                b, db, ddb = smoothstep(np.array([local / GROUND_JOIN_S]))
                pos = pos + (1 - b[0]) * self.offset
                vel = vel - db[0] / GROUND_JOIN_S * self.offset
                acc = acc - ddb[0] / GROUND_JOIN_S**2 * self.offset
        elif ph.name == "hold":
            pos, vel, acc = self.end, zero, zero
        else:
            pos, vel, acc = min_jerk(
                self.end, self.ground, self.phase("land").duration, t - self.phase("land").start
            )
        return ph.name, (pos, vel, acc, yaw)
