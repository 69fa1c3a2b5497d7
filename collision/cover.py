"""How far a rigid part can move when its object's pose varies over its bounds: the cover.

An object's true pose is its nominal one moved by an offset d (each axis within its bounds)
and turned about its centre by yaw, roll and pitch offsets. A point q of the part (relative to
the object's centre) then moves by d + (E - I) q, where E is the turn; |(E - I) q| is at most
the chord 2 sin(theta / 2) |q| of the turn's angle theta. Every point of the moved part lies
within that distance of the nominal part, so the nominal part grown by it (half extents or
radius + cover) contains the true part for every pose within the bounds.

- Upright objects turned by yaw alone turn about the vertical through their centre: a point
  moves by at most d_xy + chord(yaw) * (its distance from that vertical) across and |dz| up.
- With roll or pitch the turn's angle is at most |yaw| + |roll| + |pitch| (the rotation
  metric is bi-invariant, so each Euler factor moves the pose by at most its own angle) and
  the chord applies to the point's whole distance from the centre.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from collision.track import PoseBounds


def chord(angle: float) -> float:
    """The most a unit vector moves when turned by at most `angle` (rad)."""
    return 2.0 * math.sin(min(abs(angle), math.pi) / 2.0)


def turn_bound(b: PoseBounds) -> float:
    """The largest angle the object's pose can turn by: |yaw| + |roll| + |pitch| bounds."""
    return b.largest(3) + b.largest(4) + b.largest(5)


def rigid_cover(points: np.ndarray, center: np.ndarray, b: PoseBounds) -> float:
    """The most any of `points` (a part's corners, in the world, nominal pose) moves when the
    object centred at `center` takes any pose within `b`. A convex part moves no further than
    its farthest corner, so its corners suffice."""
    q = np.asarray(points, dtype=float).reshape(-1, 3) - np.asarray(center, dtype=float)
    dx, dy, dz = b.largest(0), b.largest(1), b.largest(2)
    if not b.tilted:  # a turn about the vertical through the centre
        across = math.hypot(dx, dy) + chord(b.largest(3)) * float(
            np.max(np.hypot(q[:, 0], q[:, 1]))
        )
        return math.hypot(across, dz)
    return math.sqrt(dx * dx + dy * dy + dz * dz) + chord(turn_bound(b)) * float(
        np.max(np.linalg.norm(q, axis=1))
    )


def box_corners(center: np.ndarray, axes: np.ndarray, half: np.ndarray) -> np.ndarray:
    """The 8 corners of an oriented box (rows of `axes` are its local x, y, z)."""
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
    return np.asarray(center, dtype=float) + (signs * np.asarray(half, dtype=float)) @ np.asarray(
        axes, dtype=float
    )
