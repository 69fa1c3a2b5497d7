"""Clearance: the exact distance from points to the nearest part, computed analytically.

Signed: positive outside every part, negative inside one (minus the depth). Boxes are measured in
their own frame (clamp to the half extents); a finite vertical cylinder by its radial and axial
excess. Vectorised over N points x P parts; `tests/planners/test_trajectory_clearance.py` checks
it against python-fcl's `fcl.distance` on the same shapes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from collision.parts import BoxPart, CylinderPart, Part


def _box_distance(p: np.ndarray, box: BoxPart) -> np.ndarray:
    q = np.abs((p - box.center) @ box.axes.T) - box.half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return outside + inside


def _cylinder_distance(p: np.ndarray, cyl: CylinderPart) -> np.ndarray:
    dr = np.linalg.norm(p[:, :2] - cyl.xy, axis=1) - cyl.radius
    mid, half = 0.5 * (cyl.z_low + cyl.z_high), 0.5 * (cyl.z_high - cyl.z_low)
    dz = np.abs(p[:, 2] - mid) - half
    q = np.stack([dr, dz], axis=1)
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def part_distances(points: np.ndarray, parts: Sequence[Part]) -> np.ndarray:
    """(N, P) signed distances from each point to each part."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    cols = [
        _box_distance(p, part) if isinstance(part, BoxPart) else _cylinder_distance(p, part)
        for part in parts
    ]
    return np.stack(cols, axis=1) if cols else np.full((len(p), 0), np.inf)


def min_clearance(points: np.ndarray, parts: Sequence[Part]) -> tuple[float, str, int]:
    """(distance, part name, point index) of the closest approach of `points` to `parts`."""
    d = part_distances(points, parts)
    if d.size == 0:
        return float("inf"), "", 0
    i, j = np.unravel_index(np.argmin(d), d.shape)
    return float(d[i, j]), parts[j].name, int(i)
