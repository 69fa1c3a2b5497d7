"""The FCL reference: the same inflated parts as `World`, asked through python-fcl.

Parts come from `collision.parts` (via `World`'s `grow`), never recomputed here. Each `BoxPart`
becomes an `fcl.Box` of its full extents, posed at its centre with rotation `axes.T` (the box's
local axes as columns); each `CylinderPart` becomes an `fcl.Cylinder` (FCL's axis is local z,
centred on the origin), translated to the middle of its z range.

How a segment p0 -> p1 of length L > 0 is asked about: as a shape whose point set *is* the
segment, posed at the midpoint with local z along p1 - p0:
- against boxes, as `fcl.Box(0, 0, L)`: a box with zero x and y extent is exactly the segment,
  and box-box pairs take FCL's closed-form separating-axis routine (no iterative solver);
- against cylinders, as `fcl.Capsule(0, L)`: a capsule of radius 0 is exactly the segment (the
  Minkowski sum of the segment and a ball of radius 0). Capsule-cylinder goes through libccd's
  MPR, which is exact up to its tolerance: it misses only hits within about 1e-6 m of the surface.
A zero-length segment is a point, asked as `fcl.Sphere(0)`, which takes FCL's closed-form
sphere-box and sphere-cylinder routines. Triangles (`TriangleP` is unsupported against
cylinders) and `continuousCollide` (misses hits) are deliberately not used.

Guards: MPR can hang on degenerate pairs (a segment parallel to a flat shape). No segment ever
meets MPR against a flat shape here: zero-length segments are points, boxes (which may be flat)
only meet the closed-form box-box and sphere-box routines, and a cylinder with no volume
(radius or height <= 0) is refused when the world is built.

The arena is not an FCL object: it is handled analytically, exactly as in `World` (a segment
collides when an endpoint lies outside the arena box, which is convex).

Broad phase: a bounding-sphere test per (segment, part), vectorised and padded by 1e-6 m, from
the FCL objects' own translations and sizes; only surviving pairs reach `fcl.collide`, each with
a fresh `CollisionResult` (python-fcl results accumulate across calls).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import fcl
import numpy as np

from collision.base import PartsWorld

_PAD = 1e-6  # broad-phase padding (m): far above rounding, far below any part size


def _segment_poses(p0: np.ndarray, p1: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Midpoints, lengths and (w, x, y, z) quaternions turning local z onto each segment."""
    d = p1 - p0
    length = np.sqrt(np.einsum("ij,ij->i", d, d))
    with np.errstate(divide="ignore", invalid="ignore"):
        u = d / length[:, None]
    u[length == 0.0] = (0.0, 0.0, 1.0)
    u[u[:, 2] < 0.0] *= -1.0  # a segment has no direction: keep u_z >= 0 so 1 + u_z >= 1
    # the shortest-arc rotation z -> u: q ~ (1 + u_z, z x u) = (1 + u_z, -u_y, u_x, 0)
    q = np.stack([1.0 + u[:, 2], -u[:, 1], u[:, 0], np.zeros(len(u))], axis=1)
    q /= np.sqrt(np.einsum("ij,ij->i", q, q))[:, None]
    return 0.5 * (p0 + p1), length, q


@dataclass
class FclWorld(PartsWorld):
    """`World`'s parts as FCL objects; same constructors and query methods as `World`."""

    def __post_init__(self) -> None:
        super().__post_init__()
        boxes, cyls = self.boxes, self.cylinders
        objects: list[fcl.CollisionObject] = []
        centers, radii = [], []
        for b in boxes:
            if np.any(np.asarray(b.half) < 0.0):
                raise ValueError(f"{b.name}: negative half extent {tuple(b.half)}")
            side = 2.0 * np.asarray(b.half, dtype=float)
            tf = fcl.Transform(np.asarray(b.axes, dtype=float).T, np.asarray(b.center, float))
            objects.append(fcl.CollisionObject(fcl.Box(*side), tf))
        for c in cyls:
            height = c.z_high - c.z_low
            if not (c.radius > 0.0 and height > 0.0):
                raise ValueError(f"{c.name}: a cylinder needs radius > 0 and height > 0")
            mid = np.array([c.xy[0], c.xy[1], 0.5 * (c.z_low + c.z_high)], dtype=float)
            objects.append(fcl.CollisionObject(fcl.Cylinder(c.radius, height), fcl.Transform(mid)))
        self._objects = objects
        self._n_boxes = len(boxes)
        # bounding spheres from the FCL objects themselves (not from `Part.aabb`)
        for k, obj in enumerate(objects):
            centers.append(obj.getTranslation())
            if k < self._n_boxes:
                radii.append(float(np.linalg.norm(boxes[k].half)))
            else:
                c = cyls[k - self._n_boxes]
                radii.append(float(np.hypot(c.radius, 0.5 * (c.z_high - c.z_low))))
        self._sphere_c = np.array(centers, dtype=float).reshape(-1, 3)
        self._sphere_r = np.array(radii, dtype=float) + _PAD
        self._request = fcl.CollisionRequest()

    def _candidates(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """(N, P) bool: the segment passes within a part's (padded) bounding sphere."""
        d = (p1 - p0)[:, None, :]
        w = self._sphere_c[None, :, :] - p0[:, None, :]
        dd = np.sum(d * d, axis=2)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(dd > 0.0, np.sum(w * d, axis=2) / dd, 0.0)
        t = np.clip(t, 0.0, 1.0)
        gap = w - t[:, :, None] * d
        return np.sum(gap * gap, axis=2) <= self._sphere_r[None, :] ** 2

    def _collide(self, query: fcl.CollisionObject, k: int) -> bool:
        return fcl.collide(query, self._objects[k], self._request, fcl.CollisionResult()) > 0

    def _hits(self, p0: np.ndarray, p1: np.ndarray, rows: np.ndarray, first_only: bool):
        """Narrow phase for the candidate pairs of `rows`; (N, P) bool hits."""
        n, n_parts = len(p0), len(self._objects)
        hits = np.zeros((n, n_parts), dtype=bool)
        if n_parts == 0 or len(rows) == 0:
            return hits
        cand = self._candidates(p0[rows], p1[rows])
        mid, length, quat = _segment_poses(p0[rows], p1[rows])
        for r in np.flatnonzero(cand.any(axis=1)):
            i = int(rows[r])
            ks = np.flatnonzero(cand[r])
            tf = fcl.Transform(quat[r], mid[r])
            L = float(length[r])
            as_box = as_capsule = None
            if L == 0.0:
                as_box = as_capsule = fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform(mid[r]))
            for k in ks:
                k = int(k)
                if k < self._n_boxes:
                    if as_box is None:
                        as_box = fcl.CollisionObject(fcl.Box(0.0, 0.0, L), tf)
                    hit = self._collide(as_box, k)
                else:
                    if as_capsule is None:
                        as_capsule = fcl.CollisionObject(fcl.Capsule(0.0, L), tf)
                    hit = self._collide(as_capsule, k)
                if hit:
                    hits[i, k] = True
                    if first_only:
                        break
        return hits

    def segments_hit_parts(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """(N, P) bool: which part each segment meets (columns as `part_names`), per FCL."""
        p0, p1 = self._as_segments(p0, p1)
        return self._hits(p0, p1, np.arange(len(p0)), first_only=False)

    def segments_collide(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """(N,) bool: arena analytically, then FCL only for segments inside the arena."""
        p0, p1 = self._as_segments(p0, p1)
        self.segment_checks += len(p0)
        out = self._outside_arena(p0) | self._outside_arena(p1)
        hits = self._hits(p0, p1, np.flatnonzero(~out), first_only=True)
        return out | hits.any(axis=1)

    def segment_collides(self, p0: Sequence[float], p1: Sequence[float]) -> bool:
        """One segment."""
        return bool(self.segments_collide(p0, p1)[0])

    def points_collide(self, p: np.ndarray) -> np.ndarray:
        """(N,) bool: point inside a part (FCL, as a radius-0 sphere) or outside the arena."""
        p = self._as_points(p)
        out = self._outside_arena(p)
        return out | self._hits(p, p, np.flatnonzero(~out), first_only=True).any(axis=1)

    def point_collides(self, p: Sequence[float]) -> bool:
        """One point."""
        return bool(self.points_collide(p)[0])
