"""Geometry and nothing else: inflated parts, exact analytic tests, the FCL reference.

The track model
    Track, Gate, GateType, Obstacle, Arena, Margins     plain frozen values every layer reads
The collision world
    World.from_track(track)     the inflated parts with the exact analytic checker
                                (``segments_collide``, ``segment_collides``, ``point_collides``)
Names load on first use (``import collision.track`` does not load numba). Elsewhere
(imported where needed, they pull in heavier libraries)
    collision.fcl_backend.FclWorld      the python-fcl reference built from the same parts
    collision.ompl_checkers             the checker handed to OMPL
    collision.gates                     every gate fact: frame, opening, approach points,
                                        the crossing and order-prefix rules
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from collision.lazy import lazy_attributes

if TYPE_CHECKING:  # what IDEs and type checkers see; loaded lazily at run time
    from collision.track import Arena, Gate, GateType, Margins, Obstacle, Track
    from collision.world import World

_LAZY = {
    **{name: "collision.track" for name in ("Arena", "Gate", "GateType", "Margins", "Obstacle")},
    "Track": "collision.track",
    "World": "collision.world",  # the compiled kernel: numba loads on first use only
}

__all__ = ["Arena", "Gate", "GateType", "Margins", "Obstacle", "Track", "World"]

__getattr__, __dir__ = lazy_attributes(__name__, _LAZY)
