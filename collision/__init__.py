"""Geometry and nothing else: inflated parts, exact analytic tests, the FCL reference."""

from collision.track import Arena, Gate, GateType, Margins, Obstacle, Track
from collision.world import World

__all__ = ["Arena", "Gate", "GateType", "Margins", "Obstacle", "Track", "World"]
