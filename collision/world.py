"""The World: a track's inflated parts and arena, with the analytic checker over them.

Built once from a `Track`; parts come from `collision.parts`, the single source of geometry.
A point collides inside (or on) an inflated part or outside the arena; a segment collides when
any of its points does. `grow` adds a further margin on every face of every part (a cylinder's
bottom drops by it too) and shrinks the arena by the same amount: the equivalence tests use it
to label cases near a surface (grow = +eps and -eps bracket every surface, the ground included).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from collision import analytic, scalar
from collision.parts import BoxPart, CylinderPart, Part, track_parts
from collision.track import Arena, Track


def _grown(part: Part, grow: float) -> Part:
    if grow == 0.0:
        return part
    if isinstance(part, BoxPart):
        return BoxPart(part.name, part.center, part.axes, part.half + grow)
    return CylinderPart(
        part.name, part.xy, part.radius + grow, part.z_low - grow, part.z_high + grow
    )


@dataclass
class World:
    parts: Sequence[Part]
    arena_low: np.ndarray
    arena_high: np.ndarray
    segment_checks: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        self.parts = tuple(self.parts)
        self.arena_low = np.asarray(self.arena_low, dtype=float)
        self.arena_high = np.asarray(self.arena_high, dtype=float)
        boxes = [p for p in self.parts if isinstance(p, BoxPart)]
        cyls = [p for p in self.parts if isinstance(p, CylinderPart)]
        self.boxes, self.cylinders = boxes, cyls
        self.box_center = np.array([b.center for b in boxes], dtype=float).reshape(-1, 3)
        self.box_axes = np.array([b.axes for b in boxes], dtype=float).reshape(-1, 3, 3)
        self.box_half = np.array([b.half for b in boxes], dtype=float).reshape(-1, 3)
        self.cyl_xy = np.array([c.xy for c in cyls], dtype=float).reshape(-1, 2)
        self.cyl_r = np.array([c.radius for c in cyls], dtype=float)
        self.cyl_low = np.array([c.z_low for c in cyls], dtype=float)
        self.cyl_high = np.array([c.z_high for c in cyls], dtype=float)
        self._scalar_parts = self._scalar_table()

    @classmethod
    def from_track(cls, track: Track, grow: float = 0.0) -> World:
        parts = [_grown(p, grow) for p in track_parts(track, inflated=True)]
        return cls.from_parts(parts, track.arena, grow)

    @classmethod
    def from_parts(cls, parts: Sequence[Part], arena: Arena, grow: float = 0.0) -> World:
        low = np.asarray(arena.low, dtype=float) + grow
        high = np.asarray(arena.high, dtype=float) - grow
        return cls(parts, low, high)

    @property
    def part_names(self) -> list[str]:
        """Names in the column order of `segments_hit_parts`: boxes first, then cylinders."""
        return [p.name for p in self.boxes] + [p.name for p in self.cylinders]

    # ---- batch path -------------------------------------------------------------------------
    def _outside_arena(self, p: np.ndarray) -> np.ndarray:
        return np.any(p < self.arena_low, axis=1) | np.any(p > self.arena_high, axis=1)

    def segments_hit_parts(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """(N, P) bool: which part each segment meets (columns as `part_names`)."""
        p0 = np.asarray(p0, dtype=float).reshape(-1, 3)
        p1 = np.asarray(p1, dtype=float).reshape(-1, 3)
        bh = analytic.box_hits(p0, p1, self.box_center, self.box_axes, self.box_half)
        ch = analytic.cylinder_hits(
            p0, p1, self.cyl_xy, self.cyl_r, self.cyl_low, self.cyl_high
        )
        return np.concatenate([bh, ch], axis=1)

    def segments_collide(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """(N,) bool for segments p0[i] -> p1[i], all parts in one vectorised expression."""
        p0 = np.asarray(p0, dtype=float).reshape(-1, 3)
        p1 = np.asarray(p1, dtype=float).reshape(-1, 3)
        self.segment_checks += len(p0)
        out = self._outside_arena(p0) | self._outside_arena(p1)
        return out | self.segments_hit_parts(p0, p1).any(axis=1)

    def points_collide(self, p: np.ndarray) -> np.ndarray:
        """(N,) bool: point inside an inflated part or outside the arena."""
        p = np.asarray(p, dtype=float).reshape(-1, 3)
        inb = analytic.points_in_boxes(p, self.box_center, self.box_axes, self.box_half)
        inc = analytic.points_in_cylinders(
            p, self.cyl_xy, self.cyl_r, self.cyl_low, self.cyl_high
        )
        return self._outside_arena(p) | inb.any(axis=1) | inc.any(axis=1)

    # ---- scalar path ------------------------------------------------------------------------
    def _scalar_table(self) -> list[tuple]:
        table = []
        for b in self.boxes:
            lo, hi = b.aabb()
            args = (tuple(b.center), tuple(tuple(a) for a in b.axes), tuple(b.half))
            table.append((*lo, *hi, scalar.segment_hits_box, args))
        for c in self.cylinders:
            lo, hi = c.aabb()
            args = (float(c.xy[0]), float(c.xy[1]), c.radius**2, c.z_low, c.z_high)
            table.append((*lo, *hi, scalar.segment_hits_cylinder, args))
        return [tuple(float(v) if isinstance(v, np.floating) else v for v in t) for t in table]

    def segment_collides(self, p0: Sequence[float], p1: Sequence[float]) -> bool:
        """One segment, plain floats: the path OMPL's motion validator takes."""
        self.segment_checks += 1
        x0, y0, z0 = float(p0[0]), float(p0[1]), float(p0[2])
        x1, y1, z1 = float(p1[0]), float(p1[1]), float(p1[2])
        lo, hi = self.arena_low, self.arena_high
        if not (
            lo[0] <= x0 <= hi[0] and lo[1] <= y0 <= hi[1] and lo[2] <= z0 <= hi[2]
            and lo[0] <= x1 <= hi[0] and lo[1] <= y1 <= hi[1] and lo[2] <= z1 <= hi[2]
        ):
            return True
        sx0, sx1 = (x0, x1) if x0 <= x1 else (x1, x0)
        sy0, sy1 = (y0, y1) if y0 <= y1 else (y1, y0)
        sz0, sz1 = (z0, z1) if z0 <= z1 else (z1, z0)
        a, b = (x0, y0, z0), (x1, y1, z1)
        for bx0, by0, bz0, bx1, by1, bz1, test, args in self._scalar_parts:
            if sx1 < bx0 or sx0 > bx1 or sy1 < by0 or sy0 > by1 or sz1 < bz0 or sz0 > bz1:
                continue
            if test(a, b, *args):
                return True
        return False

    def point_collides(self, p: Sequence[float]) -> bool:
        """One point: a zero-length segment."""
        return self.segment_collides(p, p)
