"""Clearance: the exact distance from points to the nearest part, computed analytically.

Signed: positive outside every part, negative inside one (minus the depth). Boxes are measured in
their own frame (clamp to the half extents); a finite vertical cylinder by its radial and axial
excess. Vectorised over N points x P parts; `tests/planners/test_trajectory_clearance.py` checks
it against python-fcl's `fcl.distance` on the same shapes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from collision.compiled import compiled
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


@compiled
def _nearest(p, box_c, box_axes, box_half, cyl):
    """(distance, part column, point index) of the least of `part_distances`' formulas over
    points x parts, boxes first then cylinders (their order in the parts); ties: the first
    point, then the first part, as numpy's argmin over the (N, P) matrix."""
    best, arg_part, arg_point = math.inf, -1, 0
    nb, nc = box_c.shape[0], cyl.shape[0]
    for i in range(p.shape[0]):
        for k in range(nb + nc):
            if k < nb:
                out2, inside = 0.0, -math.inf
                for r in range(3):
                    local = 0.0
                    for c in range(3):
                        local += (p[i, c] - box_c[k, c]) * box_axes[k, r, c]
                    q = abs(local) - box_half[k, r]
                    out2 += max(q, 0.0) ** 2
                    inside = max(inside, q)
                d = math.sqrt(out2) + min(inside, 0.0)
            else:
                j = k - nb
                dr = math.hypot(p[i, 0] - cyl[j, 0], p[i, 1] - cyl[j, 1]) - cyl[j, 2]
                dz = abs(p[i, 2] - 0.5 * (cyl[j, 3] + cyl[j, 4])) - 0.5 * (cyl[j, 4] - cyl[j, 3])
                d = math.hypot(max(dr, 0.0), max(dz, 0.0)) + min(max(dr, dz), 0.0)
            if d < best:
                best, arg_part, arg_point = d, k, i
    return best, arg_part, arg_point


def nearest_approach(points: np.ndarray, parts: Sequence[Part]) -> tuple[float, str, int]:
    """`min_clearance` for many points (a line's dense samples: ~1000 x 40 parts, where the
    (N, P) matrix cost a re-solve in flight 7 ms of its 50 ms wait), compiled, without the
    matrix; the same formulas, to within rounding."""
    p = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3))
    box = [k for k, part in enumerate(parts) if isinstance(part, BoxPart)]
    cyl = [k for k, part in enumerate(parts) if not isinstance(part, BoxPart)]
    if not parts or len(p) == 0:
        return float("inf"), "", 0
    box_c = np.array([parts[k].center for k in box], dtype=float).reshape(-1, 3)
    box_axes = np.array([parts[k].axes for k in box], dtype=float).reshape(-1, 3, 3)
    box_half = np.array([parts[k].half for k in box], dtype=float).reshape(-1, 3)
    cyl_rows = np.array(
        [[*parts[k].xy, parts[k].radius, parts[k].z_low, parts[k].z_high] for k in cyl],
        dtype=float,
    ).reshape(-1, 5)
    d, k, i = _nearest(p, box_c, box_axes, box_half, cyl_rows)
    return float(d), parts[(box + cyl)[k]].name, int(i)
