"""The two shapes every part is: an oriented box and a vertical finite cylinder.

Their own module, below `collision.gates` (which makes a gate's bars from them) and
`collision.parts` (which makes a track's parts), so neither imports the other back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
