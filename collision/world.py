"""The World: a track's inflated parts and arena, with the analytic checker over them.

Built once from a `Track`; parts come from `collision.parts`, the single source of geometry.
A point collides inside (or on) an inflated part or outside the arena; a segment collides when
any of its points does. `grow` adds a further margin on every face of every part (a cylinder's
bottom drops by it too) and shrinks the arena by the same amount: the equivalence tests use it
to label cases near a surface (grow = +eps and -eps bracket every surface, the ground included).

Every query is one call into the compiled kernel (`collision.kernel`) over `geometry`, the
parts and arena as the kernel reads them; compiled planners pass `geometry` to the kernel
themselves. `segment_checks` counts segments asked about (a point counts as one).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from collision import kernel
from collision.base import PartsWorld

_segment_hits = kernel.segment_hits
_point_hits = kernel.point_hits


@dataclass
class World(PartsWorld):
    """The analytic checker over a track's inflated parts (see the module docstring)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.geometry = kernel.geometry(self.boxes, self.cylinders, self.arena_low, self.arena_high)

    def segments_hit_parts(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """(N, P) bool: which part each segment meets (columns as `part_names`)."""
        p0, p1 = self._as_segments(p0, p1)
        return kernel.segments_hit_parts(p0, p1, self.geometry)

    def segments_collide(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """(N,) bool for segments p0[i] -> p1[i]: outside the arena or meeting a part."""
        p0, p1 = self._as_segments(p0, p1)
        self.segment_checks += len(p0)
        return kernel.segments_hit(p0, p1, self.geometry)

    def points_collide(self, p: np.ndarray) -> np.ndarray:
        """(N,) bool: point inside an inflated part or outside the arena."""
        return kernel.points_hit(self._as_points(p), self.geometry)

    def segment_collides(self, p0: Sequence[float], p1: Sequence[float]) -> bool:
        """One segment, from Python (the path of OMPL-sized questions)."""
        self.segment_checks += 1
        x0, y0, z0 = p0
        x1, y1, z1 = p1
        return _segment_hits(
            float(x0), float(y0), float(z0), float(x1), float(y1), float(z1), self.geometry
        )

    def point_collides(self, p: Sequence[float]) -> bool:
        """One point (counted as a zero-length segment)."""
        self.segment_checks += 1
        x, y, z = p
        return _point_hits(float(x), float(y), float(z), self.geometry)
