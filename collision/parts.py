"""The parts a track is made of: oriented boxes and vertical cylinders, real or inflated.

Every consumer (analytic checker, FCL, PyBullet bodies, plots) reads parts from `track_parts`,
real (`inflated=False`) or inflated as the track's margins say. A gate's bars and support come
from `collision.gates` (every gate fact lives there); a pole is one cylinder, made here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from collision.track import Track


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


def track_parts(track: Track, inflated: bool = True) -> list[Part]:
    """All parts of a track; inflated as the contract says unless `inflated=False`."""
    from collision.gates import gate_parts  # gates builds on the shapes above: import here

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
