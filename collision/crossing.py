"""Gate passes: the contract's crossing rule, the one implementation every consumer uses.

A polyline passes gate g when one of its segments crosses the plane through the gate centre
with normal n at a point inside the (un-inflated) opening, |u-offset| < o/2 and
|w-offset| < o/2, along +n for a one-way gate and either way otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collision.track import Gate, Track


@dataclass(frozen=True)
class Crossing:
    gate_id: int
    segment: int  # index i of the segment points[i] -> points[i + 1]
    t: float  # fraction along that segment where it meets the gate plane
    direction: int  # +1 along the gate normal, -1 against it


def gate_crossings(points: np.ndarray, gate: Gate) -> list[Crossing]:
    """Every crossing of the gate plane inside the opening, in path order (direction ignored)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) < 2:
        return []
    frame = gate.frame
    local = (pts - np.asarray(gate.center)) @ frame.T  # columns u, n, w
    s0, s1 = local[:-1, 1], local[1:, 1]
    # strict sign change, or leaving the plane from on it, counts once per crossing
    cand = np.nonzero(((s0 < 0) & (s1 >= 0)) | ((s0 > 0) & (s1 <= 0)))[0]
    half = gate.kind.opening / 2
    out = []
    for i in cand:
        t = s0[i] / (s0[i] - s1[i])
        hit = local[i] + t * (local[i + 1] - local[i])
        if abs(hit[0]) < half and abs(hit[2]) < half:
            out.append(Crossing(gate.id, int(i), float(t), 1 if s1[i] > s0[i] else -1))
    return out


def valid_crossings(points: np.ndarray, gate: Gate) -> list[Crossing]:
    """Crossings that count: any direction, or along +n for a one-way gate."""
    return [c for c in gate_crossings(points, gate) if not gate.one_way or c.direction > 0]


def gates_passed(points: np.ndarray, track: Track) -> list[int]:
    """The longest prefix of `track.order` that the polyline passes in order.

    Crossings are merged by position along the path; the k-th gate of the order must be passed
    after the (k-1)-th. Returns the gate ids passed, in order (a prefix of `track.order`).
    """
    events = []
    for gate in track.gates:
        for c in valid_crossings(points, gate):
            events.append((c.segment + c.t, c.gate_id))
    events.sort()
    passed: list[int] = []
    k = 0
    for _, gid in events:
        if k < len(track.order) and gid == track.order[k]:
            passed.append(gid)
            k += 1
    return passed
