"""What a flight did: gates passed (the contract's rule on the flown positions), contacts, arena.

Gate passes use `collision.gates`, the one implementation of the crossing and order rules; a
crossing's time is interpolated inside the physics step where the plane is crossed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collision.gates import passes_in_order
from collision.track import Track


@dataclass(frozen=True)
class GatePass:
    gate_id: int
    time_s: float
    offset_m: float  # distance of the crossing point from the gate centre, in the gate plane


def gate_passes(points: np.ndarray, times: np.ndarray, track: Track) -> list[GatePass]:
    """The gates of `track.order` passed in order (`collision.gates.passes_in_order`), with
    when and how close to the centre."""
    passes: list[GatePass] = []
    for c in passes_in_order(points, track):
        gate = track.gate(c.gate_id)
        t = times[c.segment] + c.t * (times[c.segment + 1] - times[c.segment])
        local = gate.frame @ (c.point(points) - np.asarray(gate.center, dtype=float))
        passes.append(GatePass(c.gate_id, float(t), float(np.hypot(local[0], local[2]))))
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
