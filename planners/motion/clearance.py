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
    """(N, P) signed distances from each point to each part: the boxes at once and the
    cylinders at once (the racing line asks for one point at a time, ~50 times a line: a
    loop over forest's 40 parts was 15 % of its CPU), each the per-part formula."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    out = np.full((len(p), len(parts)), np.inf)
    box = [k for k, part in enumerate(parts) if isinstance(part, BoxPart)]
    cyl = [k for k, part in enumerate(parts) if not isinstance(part, BoxPart)]
    if box:
        c = np.array([parts[k].center for k in box], dtype=float)  # (B, 3)
        axes = np.array([parts[k].axes for k in box], dtype=float)  # (B, 3, 3)
        half = np.array([parts[k].half for k in box], dtype=float)  # (B, 3)
        local = (p[None] - c[:, None, :]) @ axes.transpose(0, 2, 1)  # per box as one part's
        q = np.abs(local) - half[:, None, :]  # (B, N, 3)
        dist = np.linalg.norm(np.maximum(q, 0.0), axis=2) + np.minimum(q.max(axis=2), 0.0)
        out[:, box] = dist.T
    if cyl:
        xy = np.array([parts[k].xy for k in cyl], dtype=float)  # (C, 2)
        radius = np.array([parts[k].radius for k in cyl], dtype=float)
        z_low = np.array([parts[k].z_low for k in cyl], dtype=float)
        z_high = np.array([parts[k].z_high for k in cyl], dtype=float)
        dr = np.linalg.norm(p[None, :, :2] - xy[:, None, :], axis=2) - radius[:, None]
        mid, h = 0.5 * (z_low + z_high), 0.5 * (z_high - z_low)
        dz = np.abs(p[None, :, 2] - mid[:, None]) - h[:, None]
        q = np.stack([dr, dz], axis=2)  # (C, N, 2)
        dist = np.linalg.norm(np.maximum(q, 0.0), axis=2) + np.minimum(q.max(axis=2), 0.0)
        out[:, cyl] = dist.T
    return out


def min_clearance(points: np.ndarray, parts: Sequence[Part]) -> tuple[float, str, int]:
    """(distance, part name, point index) of the closest approach of `points` to `parts`."""
    d = part_distances(points, parts)
    if d.size == 0:
        return float("inf"), "", 0
    i, j = np.unravel_index(np.argmin(d), d.shape)
    return float(d[i, j]), parts[j].name, int(i)
