"""Every fact about a gate, in one module: its frame, bars and support, opening, inflation,
approach points, the crossing rule and the order-prefix rule.

The track contract (experiments/tracks/TRACK_FORMAT.md) defines these; the collision world,
the planners' legs, the validator, the flight's gate-pass detection and the plots all ask here,
so they cannot disagree about where a gate is or what passing it means.

- Frame: rows u, n, w. n = (cos yaw, sin yaw, 0) is the direction of flight through the gate,
  u = (-sin yaw, cos yaw, 0) runs along the horizontal bars (left bar at -u), w = z up.
- Parts: four bars of the frame (edge `opening + 2 * frame_width` outside, `frame_width` wide,
  `frame_depth` thick along n) and, under the bottom bar, a support pole down to the ground;
  each grown by the inflation `margins.safety + margins.gate_uncertainty` in a collision world.
- Opening: the square |u-offset| < opening / 2, |w-offset| < opening / 2 in the gate plane
  (un-inflated); it must lie wholly above the ground.
- Approach points: centre -/+ approach * n; a leg ends at one and the next starts at the other.
- Crossing rule: a polyline passes a gate when one of its segments crosses the gate plane inside
  the opening, along +n for a one-way gate and either way otherwise.
- Order-prefix rule: gates count in `track.order`'s order only; what a path passed is the
  longest prefix of the order whose gates it crosses one after the other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from collision.shapes import BoxPart, CylinderPart, Part

if TYPE_CHECKING:
    from collision.track import Gate, Margins, Track

DEFAULT_APPROACH = 0.3  # metres from the gate centre along its normal (the seed's value)


# ---- frame and shape -------------------------------------------------------------------------


def gate_frame(yaw: float) -> np.ndarray:
    """Rows u, n, w of a gate turned by `yaw`: the frame of the contract's part table."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[-s, c, 0.0], [c, s, 0.0], [0.0, 0.0, 1.0]])


def gate_inflation(margins: Margins) -> float:
    """How much every gate part grows in the collision world: safety + gate uncertainty."""
    return margins.safety + margins.gate_uncertainty


def free_opening(gate: Gate, margins: Margins) -> float:
    """Edge of the square left free inside the inflated frame: opening - 2 * inflation. A gate
    with nothing left (<= 0) cannot be flown through."""
    return gate.kind.opening - 2 * gate_inflation(margins)


def opening_bottom(gate: Gate) -> float:
    """Height of the opening's lower edge (un-inflated); the contract wants it above 0."""
    return float(gate.center[2]) - gate.kind.opening / 2


def frame_bottom(gate: Gate) -> float:
    """Height of the bottom bar's underside: below it the support pole stands."""
    return opening_bottom(gate) - gate.kind.frame_width


def gate_parts(gate: Gate, grow: float = 0.0) -> list[Part]:
    """The contract's four bars and support of `gate`, each grown by `grow` (0 = real shape)."""
    k = gate.kind
    o, f, d = k.opening, k.frame_width, k.frame_depth
    s = o / 2 + f / 2
    c = np.asarray(gate.center, dtype=float)
    frame = gate_frame(gate.yaw)
    u, w = frame[0], frame[2]
    horizontal = np.array([(o + 2 * f) / 2, d / 2, f / 2]) + grow
    vertical = np.array([f / 2, d / 2, (o + 2 * f) / 2]) + grow
    label = f"gate {gate.id}"
    parts: list[Part] = [
        BoxPart(f"{label} top bar", c + s * w, frame, horizontal),
        BoxPart(f"{label} bottom bar", c - s * w, frame, horizontal),
        BoxPart(f"{label} left bar", c - s * u, frame, vertical),
        BoxPart(f"{label} right bar", c + s * u, frame, vertical),
    ]
    support_top = frame_bottom(gate)
    if support_top > 0:
        parts.append(
            CylinderPart(
                f"{label} support", c[:2].copy(), k.support_radius + grow, 0.0, support_top + grow
            )
        )
    return parts


# ---- legs meet gates at the approach points --------------------------------------------------


def approach_points(
    gate: Gate, distance: float = DEFAULT_APPROACH
) -> tuple[np.ndarray, np.ndarray]:
    """(before, after): the points at -distance and +distance along the gate normal."""
    c = np.asarray(gate.center, dtype=float)
    n = gate_frame(gate.yaw)[1]
    return c - distance * n, c + distance * n


def gate_passage(
    gate: Gate, current: np.ndarray, distance: float = DEFAULT_APPROACH
) -> tuple[np.ndarray, np.ndarray]:
    """(entry, exit) for a pass through `gate` coming from `current`.

    The entry is the approach point nearer `current` (always the -n one for a one-way gate,
    so the pass goes along +n); the exit is the other one. A tie goes to the -n side.
    """
    before, after = approach_points(gate, distance)
    if gate.one_way:
        return before, after
    p = np.asarray(current, dtype=float)
    if np.linalg.norm(after - p) < np.linalg.norm(before - p):
        return after, before
    return before, after


# ---- the crossing rule and the order-prefix rule ---------------------------------------------


@dataclass(frozen=True)
class Crossing:
    gate_id: int
    segment: int  # index i of the segment points[i] -> points[i + 1]
    t: float  # fraction along that segment where it meets the gate plane
    direction: int  # +1 along the gate normal, -1 against it

    def point(self, points: np.ndarray) -> np.ndarray:
        """Where the polyline `points` meets the gate plane."""
        a, b = points[self.segment], points[self.segment + 1]
        return a + self.t * (b - a)


def gate_crossings(points: np.ndarray, gate: Gate) -> list[Crossing]:
    """Every crossing of the gate plane inside the opening, in path order (direction ignored)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) < 2:
        return []
    frame = gate_frame(gate.yaw)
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


def passes_in_order(points: np.ndarray, track: Track) -> list[Crossing]:
    """The crossings that make the longest prefix of `track.order` passed in order.

    Crossings are merged by position along the path; the k-th gate of the order counts only
    when crossed after the (k-1)-th. One crossing per gate of the prefix, in order.
    """
    events = [c for gate in track.gates for c in valid_crossings(points, gate)]
    events.sort(key=lambda c: (c.segment + c.t, c.gate_id))
    passed: list[Crossing] = []
    for c in events:
        if len(passed) < len(track.order) and c.gate_id == track.order[len(passed)]:
            passed.append(c)
    return passed


def gates_passed(points: np.ndarray, track: Track) -> list[int]:
    """The gate ids of `passes_in_order`: a prefix of `track.order`."""
    return [c.gate_id for c in passes_in_order(points, track)]
