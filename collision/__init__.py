"""Geometry and nothing else: inflated parts, exact analytic tests, the FCL reference.

The track model
    Track, Gate, GateType, Obstacle, Arena, Margins     plain frozen values every layer reads
The collision world
    World.from_track(track)     the inflated parts with the exact analytic checker
                                (``segments_collide``, ``segment_collides``, ``point_collides``)
Elsewhere (imported where needed, they pull in heavier libraries)
    collision.fcl_backend.FclWorld      the python-fcl reference built from the same parts
    collision.ompl_checkers             the checker handed to OMPL
    collision.gates                     every gate fact: frame, opening, approach points,
                                        the crossing and order-prefix rules
"""

from collision.track import Arena, Gate, GateType, Margins, Obstacle, Track
from collision.world import World

__all__ = ["Arena", "Gate", "GateType", "Margins", "Obstacle", "Track", "World"]
