"""Gate and pole geometry: the one place a part's shape, pose and size are computed.

Every consumer (analytic checker, FCL, PyBullet bodies, plots, gate-pass detection) reads parts
from here, real (`inflation=False`) or inflated as the track's margins say.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collision.track import Gate, Track


@dataclass(frozen=True)
class BoxPart:
    """An oriented box: `axes` rows are its local x, y, z in the world; `half` its half extents."""

    name: str
    center: np.ndarray
    axes: np.ndarray
    half: np.ndarray

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        r = np.abs(self.axes.T) @ self.half
        return self.center - r, self.center + r


@dataclass(frozen=True)
class CylinderPart:
    """A vertical finite cylinder: axis through `xy`, from `z_low` to `z_high`."""

    name: str
    xy: np.ndarray
    radius: float
    z_low: float
    z_high: float

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.array([self.xy[0] - self.radius, self.xy[1] - self.radius, self.z_low])
        hi = np.array([self.xy[0] + self.radius, self.xy[1] + self.radius, self.z_high])
        return lo, hi


Part = BoxPart | CylinderPart


def gate_parts(gate: Gate, grow: float = 0.0) -> list[Part]:
    """The contract's four bars and support of `gate`, each grown by `grow` (0 = real shape)."""
    k = gate.kind
    o, f, d = k.opening, k.frame_width, k.frame_depth
    s = o / 2 + f / 2
    c = np.asarray(gate.center, dtype=float)
    frame = gate.frame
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
    support_top = c[2] - o / 2 - f
    if support_top > 0:
        parts.append(
            CylinderPart(
                f"{label} support", c[:2].copy(), k.support_radius + grow, 0.0, support_top + grow
            )
        )
    return parts


def track_parts(track: Track, inflated: bool = True) -> list[Part]:
    """All parts of a track; inflated as the contract says unless `inflated=False`."""
    m = track.margins
    g = m.gate_inflation if inflated else 0.0
    parts: list[Part] = []
    for gate in track.gates:
        parts.extend(gate_parts(gate, g))
    grow_r = m.obstacle_inflation if inflated else 0.0
    grow_h = m.safety if inflated else 0.0
    for i, ob in enumerate(track.obstacles, start=1):
        parts.append(
            CylinderPart(
                f"pole {i}",
                np.array(ob.pos, dtype=float),
                ob.radius + grow_r,
                0.0,
                ob.height + grow_h,
            )
        )
    return parts
