"""The parts a track is made of: oriented boxes and vertical cylinders, real or inflated.

Every consumer (analytic checker, FCL, PyBullet bodies, plots) reads parts from `track_parts`,
real (`inflated=False`) or inflated as the track's margins say. A gate's bars and support come
from `collision.gates` (every gate fact lives there); a pole is one cylinder, made here. An
inflated part grows by the safety margin plus its uncertainty: the cover of its object's pose
bounds (`collision.cover`; a pole's is the diagonal of its x, y bounds across and its z bound
on top), and at least the margins' scalar uncertainty.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from collision.gates import gate_parts
from collision.shapes import BoxPart, CylinderPart, Part

if TYPE_CHECKING:
    from collision.track import Margins, Obstacle, PoseBounds, Track

__all__ = ["BoxPart", "CylinderPart", "Part", "pole_cover", "pole_part", "track_parts"]


def pole_cover(bounds: PoseBounds | None) -> tuple[float, float]:
    """(across, up): how far a pole's side and top can move over its bounds. A pole moves
    in x and y at once, so across is the diagonal of the two bounds, not the larger."""
    if bounds is None or bounds.exact:
        return 0.0, 0.0
    return math.hypot(bounds.largest(0), bounds.largest(1)), bounds.largest(2)


def pole_part(
    index: int, ob: Obstacle, margins: Margins | None = None, bounds: PoseBounds | None = None
) -> CylinderPart:
    """Pole `index` (1-based) as a cylinder: real (no margins) or inflated by them."""
    grow_r = grow_h = 0.0
    if margins is not None:
        across, up = pole_cover(bounds if margins.cover else None)
        grow_r = margins.safety + max(margins.obstacle_uncertainty, across)
        grow_h = margins.safety + up
    return CylinderPart(
        f"pole {index}", np.array(ob.pos, dtype=float), ob.radius + grow_r, 0.0, ob.height + grow_h
    )


def track_parts(track: Track, inflated: bool = True) -> list[Part]:
    """All parts of a track; inflated as the contract says unless `inflated=False`."""
    m = track.margins
    u = track.uncertainty
    parts: list[Part] = []
    for i, gate in enumerate(track.gates):
        if inflated:
            bounds = u.gate(i) if m.cover else None
            parts.extend(gate_parts(gate, m.safety, bounds, m.gate_uncertainty))
        else:
            parts.extend(gate_parts(gate))
    for j, ob in enumerate(track.obstacles):
        parts.append(pole_part(j + 1, ob, m if inflated else None, u.obstacle(j)))
    return parts
