"""Every fact about a gate, in one module: its frame, bars and support, opening, inflation,
approach points, the crossing rule and the order-prefix rule.

The track contract (experiments/tracks/TRACK_FORMAT.md) defines these; the collision world,
the planners' legs, the validator, the flight's gate-pass detection and the plots all ask here,
so they cannot disagree about where a gate is or what passing it means.

- Frame: rows u, n, w. n = (cos yaw, sin yaw, 0) is the direction of flight through the gate,
  u = (-sin yaw, cos yaw, 0) runs along the horizontal bars (left bar at -u), w = z up. A
  tilted gate (roll, pitch) turns the three by Rz(yaw) Ry(pitch) Rx(roll) of a body whose
  x, y, z are n, u, w.
- Parts: four bars of the frame (edge `opening + 2 * frame_width` outside, `frame_width` wide,
  `frame_depth` thick along n) and, under the bottom bar, a support: a vertical pole down to
  the ground, or (a type with `stand_length`) a square stand fixed to the frame. In a
  collision world each grows by `margins.safety` plus its uncertainty: at least
  `margins.gate_uncertainty` and, when `margins.cover` is set, the cover of the gate's pose
  bounds over that part (`collision.cover`).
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

from collision.cover import box_corners, rigid_cover
from collision.shapes import BoxPart, CylinderPart, Part

if TYPE_CHECKING:
    from collision.track import Gate, Margins, PoseBounds, Track

DEFAULT_APPROACH = 0.3  # metres from the gate centre along its normal (the seed's value)


# ---- frame and shape -------------------------------------------------------------------------


def gate_frame(yaw: float) -> np.ndarray:
    """Rows u, n, w of a gate turned by `yaw`: the frame of the contract's part table."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[-s, c, 0.0], [c, s, 0.0], [0.0, 0.0, 1.0]])


def gate_rotation(yaw: float, roll: float = 0.0, pitch: float = 0.0) -> np.ndarray:
    """Rows u, n, w of a gate turned by yaw and tilted by roll (about n) and pitch (about u):
    the columns y, x, z of Rz(yaw) Ry(pitch) Rx(roll). Upright it is `gate_frame(yaw)`."""
    if roll == 0.0 and pitch == 0.0:
        return gate_frame(yaw)
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    r = rz @ ry @ rx
    return np.array([r[:, 1], r[:, 0], r[:, 2]])


def gate_inflation(margins: Margins) -> float:
    """How much a gate's bars grow in the collision world: safety + gate uncertainty (the
    readers raise `gate_uncertainty` to the largest cover of any gate's bars, so this is
    every bar's inflation for a track they read)."""
    return margins.safety + margins.gate_uncertainty


def free_opening(gate: Gate, margins: Margins) -> float:
    """Edge of the square left free inside the inflated frame: opening - 2 * inflation. A gate
    with nothing left (<= 0) cannot be flown through."""
    return gate.kind.opening - 2 * gate_inflation(margins)


def opening_bottom(gate: Gate) -> float:
    """Height of the opening's lower edge (un-inflated); the contract wants it above 0. A
    tilted gate's lowest opening corner."""
    half = gate.kind.opening / 2
    f = gate.frame
    return float(gate.center[2]) - half * (abs(f[0][2]) + abs(f[2][2]))


def frame_bottom(gate: Gate) -> float:
    """Height of the bottom bar's underside (its lowest corner when tilted): below it the
    support pole stands."""
    f = gate.frame
    return opening_bottom(gate) - gate.kind.frame_width * (abs(f[0][2]) + abs(f[2][2]))


def gate_parts(
    gate: Gate,
    grow: float = 0.0,
    bounds: PoseBounds | None = None,
    floor: float = 0.0,
) -> list[Part]:
    """The contract's four bars and support of `gate`, each grown by `grow` plus its
    uncertainty: the larger of `floor` and the cover of `bounds` over that part (no bounds, no
    cover). `gate_parts(gate)` is the real shape."""
    k = gate.kind
    o, f, d = k.opening, k.frame_width, k.frame_depth
    s = o / 2 + f / 2
    c = np.asarray(gate.center, dtype=float)
    frame = gate.frame
    u, w = frame[0], frame[2]
    horizontal = np.array([(o + 2 * f) / 2, d / 2, f / 2])
    vertical = np.array([f / 2, d / 2, (o + 2 * f) / 2])
    label = f"gate {gate.id}"
    exact = bounds is None or bounds.exact

    def box(name: str, center: np.ndarray, half: np.ndarray) -> BoxPart:
        cover = 0.0 if exact else rigid_cover(box_corners(center, frame, half), c, bounds)
        return BoxPart(name, center, frame, half + grow + max(floor, cover))

    parts: list[Part] = [
        box(f"{label} top bar", c + s * w, horizontal),
        box(f"{label} bottom bar", c - s * w, horizontal),
        box(f"{label} left bar", c - s * u, vertical),
        box(f"{label} right bar", c + s * u, vertical),
    ]
    if k.stand_length is not None:  # lsy's stand: a square box fixed under the bottom bar
        below = o / 2 + f + k.stand_length / 2
        half = np.array([k.support_radius, k.support_radius, k.stand_length / 2])
        parts.append(box(f"{label} support", c - below * w, half))
        return parts
    bottom_bar = c - s * w
    support_top = frame_bottom(gate)
    if support_top > 0:
        xy = c[:2].copy() if gate.upright else bottom_bar[:2].copy()
        radial = lift = 0.0
        if not exact:
            if bounds.tilted or not gate.upright:  # the bottom bar's corners carry it
                corners = box_corners(bottom_bar, frame, horizontal)
                radial = lift = rigid_cover(corners, c, bounds)
            else:  # a turn about its own axis: only the offset moves it
                radial = math.hypot(bounds.largest(0), bounds.largest(1))
                lift = bounds.largest(2)
        parts.append(
            CylinderPart(
                f"{label} support",
                xy,
                k.support_radius + grow + max(floor, radial),
                0.0,
                support_top + grow + max(floor, lift),
            )
        )
    return parts


def gate_covers(gate: Gate, bounds: PoseBounds | None) -> dict[str, float]:
    """Each part's cover of `bounds` (how far it can move): part name -> metres."""
    grown = gate_parts(gate, 0.0, bounds)
    real = gate_parts(gate)
    out = {}
    for a, b in zip(grown, real, strict=True):
        if isinstance(a, BoxPart):
            out[a.name] = float(a.half[0] - b.half[0])
        else:
            out[a.name] = float(max(a.radius - b.radius, a.z_high - b.z_high))
    return out


def bars_cover(gate: Gate, bounds: PoseBounds | None) -> float:
    """The largest cover of the gate's four bars: what its opening loses on each side."""
    return max(v for k, v in gate_covers(gate, bounds).items() if k.endswith("bar"))


# ---- legs meet gates at the approach points --------------------------------------------------


def approach_points(
    gate: Gate, distance: float = DEFAULT_APPROACH
) -> tuple[np.ndarray, np.ndarray]:
    """(before, after): the points at -distance and +distance along the gate normal."""
    c = np.asarray(gate.center, dtype=float)
    n = gate.frame[1]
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
