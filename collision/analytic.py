"""Exact analytic segment tests, vectorised over (segment, part) pairs.

Cylinder: the seed's quadratic. Substituting p(t) = p0 + t·d into (x-xc)² + (y-yc)² = R² gives
a·t² + b·t + c = 0 with a = dx² + dy², b = 2(dx·ox + dy·oy), c = ox² + oy² - R². The seed kept a
root in [0, 1] whose z lies below the top; that misses segments entering through a cap, lying
wholly inside, and vertical ones (a = 0). Here the roots bound the *interval* of t inside the
infinite cylinder (all t when a = 0 and c <= 0), the caps bound a second interval in z, and the
segment hits when both intersect [0, 1]; tangents (disc = 0) count, as the contract's closed
shapes require. The seed's root test is the special case where the hit is on the side wall.

Box: the seed's rectangle test on each of the six faces, t = ((R0 - P0)·N) / (D·N) and the
point at t inside the face's bounds, done in the box frame where N is an axis. A segment parallel
to a face (D·N = 0) cannot cross that face; if it lies in the face plane it either has an end on
the closed face or crosses an edge, which belongs to a perpendicular face, so the six rectangle
tests plus "an endpoint inside the box" are exact.

Every function takes arrays that broadcast against each other (pairs gathered by a broad phase,
or N segments x all parts) and performs the same floating-point operations, in the same order,
as `collision.scalar`, so the scalar and batch paths give bit-identical answers.
"""

from __future__ import annotations

import numpy as np


def _local(p: np.ndarray, center: np.ndarray, axes: np.ndarray) -> tuple:
    """Box-frame coordinates (q_x, q_y, q_z) of p, as `scalar._local` computes them."""
    x = p[..., 0] - center[..., 0]
    y = p[..., 1] - center[..., 1]
    z = p[..., 2] - center[..., 2]
    return tuple(axes[..., i, 0] * x + axes[..., i, 1] * y + axes[..., i, 2] * z for i in range(3))


def segment_box(p0, p1, center, axes, half) -> np.ndarray:
    """Bool per pair: segment p0 -> p1 meets the closed oriented box (centre, axes rows, half)."""
    q0 = _local(p0, center, axes)
    q1 = _local(p1, center, axes)
    h = tuple(half[..., k] for k in range(3))
    hit = (
        (np.abs(q0[0]) <= h[0]) & (np.abs(q0[1]) <= h[1]) & (np.abs(q0[2]) <= h[2])
    ) | ((np.abs(q1[0]) <= h[0]) & (np.abs(q1[1]) <= h[1]) & (np.abs(q1[2]) <= h[2]))
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(3):
            j, m = (k + 1) % 3, (k + 2) % 3
            dk = q1[k] - q0[k]
            dj = q1[j] - q0[j]
            dm = q1[m] - q0[m]
            moving = dk != 0.0
            for face in (-h[k], h[k]):
                t = (face - q0[k]) / dk
                ok = moving & (t >= 0.0) & (t <= 1.0)
                pj = q0[j] + t * dj
                pm = q0[m] + t * dm
                hit |= ok & (np.abs(pj) <= h[j]) & (np.abs(pm) <= h[m])
    return hit


def segment_cylinder(p0, p1, cx, cy, r2, z_low, z_high) -> np.ndarray:
    """Bool per pair: segment p0 -> p1 meets the closed vertical cylinder (r2 = radius²)."""
    x0, y0, z0 = p0[..., 0], p0[..., 1], p0[..., 2]
    dx, dy, dz = p1[..., 0] - x0, p1[..., 1] - y0, p1[..., 2] - z0
    ox, oy = x0 - cx, y0 - cy
    a = dx * dx + dy * dy
    c = ox * ox + oy * oy - r2
    b = 2.0 * (dx * ox + dy * oy)
    disc = b * b - 4.0 * a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        q = -0.5 * (b + np.copysign(np.sqrt(np.maximum(disc, 0.0)), b))
        t1 = q / a
        t2 = np.where(q != 0.0, c / q, t1)
        side = a > 0.0
        lo = np.where(side, np.minimum(t1, t2), -np.inf)
        hi = np.where(side, np.maximum(t1, t2), np.inf)
        radial = np.where(side, disc >= 0.0, c <= 0.0)
        ta = (z_low - z0) / dz
        tb = (z_high - z0) / dz
        moving = dz != 0.0
        lo = np.where(moving, np.maximum(lo, np.minimum(ta, tb)), lo)
        hi = np.where(moving, np.minimum(hi, np.maximum(ta, tb)), hi)
    axial = moving | ((z_low <= z0) & (z0 <= z_high))
    return radial & axial & (np.maximum(lo, 0.0) <= np.minimum(hi, 1.0))


def point_box(p, center, axes, half) -> np.ndarray:
    """Bool per pair: point p lies in the closed box."""
    q = _local(p, center, axes)
    return (np.abs(q[0]) <= half[..., 0]) & (np.abs(q[1]) <= half[..., 1]) & (
        np.abs(q[2]) <= half[..., 2]
    )


def point_cylinder(p, cx, cy, r2, z_low, z_high) -> np.ndarray:
    """Bool per pair: point p lies in the closed vertical cylinder (as a zero-length segment)."""
    ox, oy, z = p[..., 0] - cx, p[..., 1] - cy, p[..., 2]
    return (ox * ox + oy * oy - r2 <= 0.0) & (z_low <= z) & (z <= z_high)


# ---- N segments x all parts (every pair, no broad phase) ----------------------------------------
def box_hits(p0, p1, center, axes, half) -> np.ndarray:
    """(N, B) bool: segment i meets closed oriented box j."""
    return segment_box(p0[:, None, :], p1[:, None, :], center[None], axes[None], half[None])


def cylinder_hits(p0, p1, xy, r, z_low, z_high) -> np.ndarray:
    """(N, C) bool: segment i meets closed cylinder j."""
    r2 = np.asarray(r, dtype=float) ** 2
    return segment_cylinder(
        p0[:, None, :], p1[:, None, :], xy[None, :, 0], xy[None, :, 1], r2[None],
        z_low[None], z_high[None],
    )


def points_in_cylinders(p, xy, r, z_low, z_high) -> np.ndarray:
    """(N, C) bool: point i lies in closed cylinder j."""
    r2 = np.asarray(r, dtype=float) ** 2
    return point_cylinder(p[:, None, :], xy[None, :, 0], xy[None, :, 1], r2[None],
                          z_low[None], z_high[None])


def points_in_boxes(p, center, axes, half) -> np.ndarray:
    """(N, B) bool: point i lies in closed box j."""
    return point_box(p[:, None, :], center[None], axes[None], half[None])
