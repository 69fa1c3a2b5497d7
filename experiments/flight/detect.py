"""What a flight did: gates passed (the contract's rule on the flown positions), contacts, arena.

Gate passes use `collision.crossing`, the one implementation of the crossing rule; a crossing's
time is interpolated inside the physics step where the plane is crossed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collision.crossing import valid_crossings
from collision.track import Track


@dataclass(frozen=True)
class GatePass:
    gate_id: int
    time_s: float
    offset_m: float  # distance of the crossing point from the gate centre, in the gate plane


def gate_passes(points: np.ndarray, times: np.ndarray, track: Track) -> list[GatePass]:
    """The gates of `track.order` passed in order (as `gates_passed`), with when and how close."""
    events = []
    for gate in track.gates:
        centre = np.asarray(gate.center, dtype=float)
        for c in valid_crossings(points, gate):
            where = points[c.segment] + c.t * (points[c.segment + 1] - points[c.segment])
            t = times[c.segment] + c.t * (times[c.segment + 1] - times[c.segment])
            local = gate.frame @ (where - centre)
            events.append((c.segment + c.t, gate.id, float(t), float(np.hypot(local[0], local[2]))))
    events.sort()
    passes: list[GatePass] = []
    for _, gid, t, off in events:
        k = len(passes)
        if k < len(track.order) and gid == track.order[k]:
            passes.append(GatePass(gid, t, off))
    return passes


@dataclass
class ContactLog:
    """Contacts as events: a body is reported when the drone starts touching it."""

    touching: set[str]
    events: list[dict]

    @classmethod
    def empty(cls) -> ContactLog:
        return cls(set(), [])

    def update(self, t: float, names: set[str]) -> None:
        for name in sorted(names - self.touching):
            self.events.append({"time_s": round(float(t), 4), "body": name})
        self.touching = set(names)


def outside_arena(pos: np.ndarray, track: Track) -> bool:
    lo, hi = track.arena.low, track.arena.high
    return not all(lo[i] <= float(pos[i]) <= hi[i] for i in range(3))
