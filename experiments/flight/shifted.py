"""The racing line moved onto a gate just seen, when the line cannot be re-solved in time.

A gate's true pose differs from its nominal one by a rigid motion (an offset and a turn about
the vertical through its centre). The current line was made through the nominal pose; moved
by that motion, it crosses the true opening exactly as it crossed the nominal one. The move is
blended in and out with a quintic weight w(t) (0 before the switch, 1 while the line passes
the gate, 0 again before the next gate): p = p_old + w (T(p_old) - p_old), with velocity and
acceleration exact (T is affine). It takes microseconds, so it flies where a re-solve of the
line is late or fails; the flight takes it only when it is free in the known world, crosses
the remaining gates' true openings and keeps the vehicle's thrust and lean
(`experiments.flight.sensing.Replanner`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planners.replan import smoothstep

HOLD_S = 0.12  # s the full move is held past the gate's crossing (the frame's depth)
RAMP_DOWN_S = 0.4  # s over which the move fades after that, at most
GATE_LEAD_S = 0.04  # s before the crossing the move is complete


@dataclass(frozen=True)
class ShiftedTrajectory:
    """`base` moved by the rigid motion taking `centre` to `true_centre` and turning it by
    `turn` (rad about the vertical), weighted by w: 0 until `t0`, up to 1 at `t1`, held to
    `t2`, down to 0 at `t3` (base's clock). Looks like `base` to the flight otherwise."""

    base: object
    centre: np.ndarray
    true_centre: np.ndarray
    turn: float
    t0: float
    t1: float
    t2: float
    t3: float

    def __getattr__(self, name: str):  # duration, gate_times, yaw, first, ... : base's
        if name.startswith("_") or name == "base":
            raise AttributeError(name)
        return getattr(self.base, name)

    def _weight(self, t: np.ndarray):
        w, dw, ddw = (np.zeros_like(t) for _ in range(3))
        up = (t >= self.t0) & (t < self.t1)
        d = self.t1 - self.t0
        b, db, ddb = smoothstep((t[up] - self.t0) / d)
        w[up], dw[up], ddw[up] = b, db / d, ddb / d**2
        w[(t >= self.t1) & (t <= self.t2)] = 1.0
        down = (t > self.t2) & (t < self.t3)
        d = self.t3 - self.t2
        b, db, ddb = smoothstep((t[down] - self.t2) / d)
        w[down], dw[down], ddw[down] = 1.0 - b, -db / d, -ddb / d**2
        return w[:, None], dw[:, None], ddw[:, None]

    def states(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        p, v, a = self.base.states(t)
        c, s = math.cos(self.turn), math.sin(self.turn)
        m = np.array([[c - 1.0, -s, 0.0], [s, c - 1.0, 0.0], [0.0, 0.0, 0.0]])  # R - I
        move = (self.true_centre - self.centre) + (p - self.centre) @ m.T
        w, dw, ddw = self._weight(np.clip(t, 0.0, self.duration))
        mv, ma = v @ m.T, a @ m.T
        return (
            p + w * move,
            v + dw * move + w * mv,
            a + ddw * move + 2 * dw * mv + w * ma,
        )

    def evaluate(self, t: float):
        from planners.motion.curve import Setpoint

        pos, vel, acc = self.states(t)
        return Setpoint(pos[0], vel[0], acc[0], self.yaw)

    def to_dict(self) -> dict:
        return self.base.to_dict()


def shifted_onto(traj, gate_index: int, nominal, true, t_start: float):
    """`traj` moved onto gate `true` (the pose `nominal` it was made through) around its
    `gate_index`-th gate crossing, the move starting at `t_start`; None when there is no room
    (the crossing is already too near)."""
    times = list(traj.gate_times)
    tg = float(times[gate_index])
    t1 = tg - GATE_LEAD_S
    if t1 - t_start < 0.05:
        return None
    t2 = tg + HOLD_S
    nxt = float(times[gate_index + 1]) if gate_index + 1 < len(times) else traj.duration
    t3 = min(t2 + RAMP_DOWN_S, max(t2 + 0.05, 0.5 * (t2 + nxt)))
    turn = (true.yaw - nominal.yaw + math.pi) % (2 * math.pi) - math.pi
    return ShiftedTrajectory(
        traj,
        np.asarray(nominal.center, dtype=float),
        np.asarray(true.center, dtype=float),
        turn,
        t_start,
        t1,
        t2,
        t3,
    )


def within_vehicle(traj, t0: float, racing, step: float = 0.005) -> bool:
    """Does `traj` from `t0` on ask for no more collective thrust and lean than the racing
    line's limits (`racing`: thrust_accel_max, max_tilt)?"""
    t = np.arange(t0, traj.duration, step)
    if len(t) == 0:
        return True
    acc = traj.states(t)[2]
    f = acc + np.array([0.0, 0.0, 9.81])
    norm = np.linalg.norm(f, axis=1)
    if racing.thrust_accel_max is not None and norm.max() > racing.thrust_accel_max:
        return False
    if racing.max_tilt is not None:
        tilt = np.arccos(np.clip(f[:, 2] / np.maximum(norm, 1e-9), -1.0, 1.0))
        if tilt.max() > racing.max_tilt:
            return False
    return True
