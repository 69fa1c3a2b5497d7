"""The parts a track is made of: oriented boxes and vertical cylinders, real or inflated.

Every consumer (analytic checker, FCL, PyBullet bodies, plots) reads parts from `track_parts`,
real (`inflated=False`) or inflated as the track's margins say. A gate's bars and support come
from `collision.gates` (every gate fact lives there); a pole is one cylinder, made here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from collision.gates import gate_parts
from collision.shapes import BoxPart, CylinderPart, Part

if TYPE_CHECKING:
    from collision.track import Track

__all__ = ["BoxPart", "CylinderPart", "Part", "track_parts"]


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
