"""What `World` and `FclWorld` share: parts split by shape, the arena, the constructors.

Both are built the same way from the same parts, so an equivalence test compares checkers and
nothing else.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Self

import numpy as np

from collision.parts import BoxPart, CylinderPart, Part, track_parts
from collision.track import Arena, Track


def grown(part: Part, grow: float) -> Part:
    """`part` grown by `grow` on every side (negative shrinks): the ε-band labelling uses it."""
    if grow == 0.0:
        return part
    if isinstance(part, BoxPart):
        return BoxPart(part.name, part.center, part.axes, part.half + grow)
    return CylinderPart(
        part.name, part.xy, part.radius + grow, part.z_low - grow, part.z_high + grow
    )


@dataclass
class PartsWorld:
    parts: Sequence[Part]
    arena_low: np.ndarray
    arena_high: np.ndarray
    segment_checks: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        self.parts = tuple(self.parts)
        self.arena_low = np.asarray(self.arena_low, dtype=float)
        self.arena_high = np.asarray(self.arena_high, dtype=float)
        self.arena = Arena(tuple(self.arena_low), tuple(self.arena_high))
        self.boxes = [p for p in self.parts if isinstance(p, BoxPart)]
        self.cylinders = [p for p in self.parts if isinstance(p, CylinderPart)]

    @classmethod
    def from_track(cls, track: Track, grow: float = 0.0) -> Self:
        parts = [grown(p, grow) for p in track_parts(track, inflated=True)]
        return cls.from_parts(parts, track.arena, grow)

    @classmethod
    def from_parts(cls, parts: Sequence[Part], arena: Arena, grow: float = 0.0) -> Self:
        """`grow` grows the parts' collision set, so the arena shrinks by the same amount."""
        low = np.asarray(arena.low, dtype=float) + grow
        high = np.asarray(arena.high, dtype=float) - grow
        return cls(parts, low, high)

    def _outside_arena(self, p: np.ndarray) -> np.ndarray:
        """(N,) bool: rows of `p` outside the arena (NaN counts as outside)."""
        return ~self.arena.contains(p.reshape(-1, 3))

    @staticmethod
    def _as_points(p) -> np.ndarray:
        """Points as a contiguous, writeable (N, 3) float64 array, whatever the caller passed
        (one array type, so the compiled kernel has one signature)."""
        a = np.asarray(p, dtype=np.float64).reshape(-1, 3)
        if not (a.flags.c_contiguous and a.flags.writeable):  # broadcast views are read-only
            a = np.array(a, order="C")
        return a

    @classmethod
    def _as_segments(cls, p0, p1) -> tuple[np.ndarray, np.ndarray]:
        """Segment ends as two `_as_points` arrays."""
        return cls._as_points(p0), cls._as_points(p1)

    @property
    def part_names(self) -> list[str]:
        """Column order of `segments_hit_parts`: boxes first, then cylinders."""
        return [p.name for p in self.boxes] + [p.name for p in self.cylinders]
