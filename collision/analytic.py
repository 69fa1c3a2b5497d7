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


def _local(p, center, axes) -> tuple:
    """Box-frame coordinates of p, as `scalar._local` computes them (same operation order).

    `p` and `center` are (x, y, z) tuples of arrays, `axes` the nine entries row by row.
    """
    x, y, z = p[0] - center[0], p[1] - center[1], p[2] - center[2]
    a = axes
    return (a[0] * x + a[1] * y + a[2] * z, a[3] * x + a[4] * y + a[5] * z,
            a[6] * x + a[7] * y + a[8] * z)


def segment_box(p0, p1, center, axes, half) -> np.ndarray:
    """Bool per pair: segment p0 -> p1 meets the closed oriented box (centre, axes rows, half).

    Arguments are component tuples of arrays that broadcast together: p0, p1, center and half
    as (x, y, z), axes as its nine entries row by row (the box's local x, y, z in the world).
    """
    q0 = _local(p0, center, axes)
    q1 = _local(p1, center, axes)
    h = half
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
    """Bool per pair: segment p0 -> p1 ((x, y, z) tuples of arrays) meets the closed vertical
    cylinder with axis (cx, cy), r2 = radius², from z_low to z_high."""
    x0, y0, z0 = p0
    dx, dy, dz = p1[0] - x0, p1[1] - y0, p1[2] - z0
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


def segment_aabb(p0, d, lo, hi) -> np.ndarray:
    """Bool per pair: segment p0 -> p0 + d meets the closed axis-aligned box [lo, hi] (slabs).

    A broad-phase test only: callers pad the boxes far beyond its rounding.
    """
    t_in = np.zeros(np.broadcast(p0[0], lo[0]).shape)
    t_out = np.ones_like(t_in)
    inside = np.ones(t_in.shape, dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(3):
            ta = (lo[k] - p0[k]) / d[k]
            tb = (hi[k] - p0[k]) / d[k]
            moving = d[k] != 0.0
            np.maximum(t_in, np.where(moving, np.minimum(ta, tb), -np.inf), out=t_in)
            np.minimum(t_out, np.where(moving, np.maximum(ta, tb), np.inf), out=t_out)
            inside &= moving | ((lo[k] <= p0[k]) & (p0[k] <= hi[k]))
    return inside & (t_in <= t_out)


def box_pairs(p0, p1, axes, center, half, faces) -> np.ndarray:
    """Bool per pair, the same tests as `segment_box` in few, wider NumPy operations.

    For the small batches a planner sends (a few dozen pairs) the cost is the number of NumPy
    calls, not the arithmetic, so both endpoints and all six faces go through each call at
    once. Arguments are per pair: p0, p1, center, half (M, 3), axes (M, 3, 3) rows, faces
    (M, 2, 3) = (-half, +half). The floating-point operations per entry are those of
    `scalar.segment_hits_box` in the same order, so the answers are bit-identical. Zero
    displacement along an axis gives t = inf or nan there, which fails 0 <= t <= 1 as the
    scalar path's `du == 0` test does; callers silence the division warnings.
    """
    rel = np.stack((p0, p1), axis=1) - center[:, None, :]  # (M, 2, 3)
    prod = rel[:, :, None, :] * axes[:, None, :, :]  # (M, 2, 3, 3): axes[i, j] * rel[j]
    q = prod[..., 0] + prod[..., 1]
    q += prod[..., 2]  # box-frame coordinates of both ends: (a0 x + a1 y) + a2 z
    hit = (np.abs(q) <= half[:, None, :]).all(axis=2).any(axis=1)  # an endpoint inside
    q0 = q[:, 0]
    dq = q[:, 1] - q0
    t = (faces - q0[:, None, :]) / dq[:, None, :]  # (M, 2, 3): face sign, face axis
    ok = (t >= 0.0) & (t <= 1.0)
    # the crossing point's coordinates on every axis; the face's own axis is masked out
    pt = q0[:, None, None, :] + t[..., None] * dq[:, None, None, :]  # (M, 2, 3 face, 3 coord)
    inside = (np.abs(pt) <= half[:, None, None, :]) | _EYE
    return hit | (inside.all(axis=3) & ok).any(axis=(1, 2))


_EYE = np.eye(3, dtype=bool)


def point_box(p, center, axes, half) -> np.ndarray:
    """Bool per pair: point p lies in the closed box (arguments as in `segment_box`)."""
    q = _local(p, center, axes)
    return (np.abs(q[0]) <= half[0]) & (np.abs(q[1]) <= half[1]) & (np.abs(q[2]) <= half[2])


def point_cylinder(p, cx, cy, r2, z_low, z_high) -> np.ndarray:
    """Bool per pair: point p lies in the closed vertical cylinder (as a zero-length segment)."""
    ox, oy, z = p[0] - cx, p[1] - cy, p[2]
    return (ox * ox + oy * oy - r2 <= 0.0) & (z_low <= z) & (z <= z_high)


def _cols(a: np.ndarray) -> tuple:
    return tuple(a[..., k] for k in range(a.shape[-1]))


# ---- N segments x all parts (every pair, no broad phase) ----------------------------------------
def box_hits(p0, p1, center, axes, half) -> np.ndarray:
    """(N, B) bool: segment i meets closed oriented box j."""
    return segment_box(_cols(p0[:, None, :]), _cols(p1[:, None, :]), _cols(center[None]),
                       _cols(axes.reshape(-1, 9)[None]), _cols(half[None]))


def cylinder_hits(p0, p1, xy, r, z_low, z_high) -> np.ndarray:
    """(N, C) bool: segment i meets closed cylinder j."""
    r2 = np.asarray(r, dtype=float) * np.asarray(r, dtype=float)
    return segment_cylinder(
        _cols(p0[:, None, :]), _cols(p1[:, None, :]), xy[None, :, 0], xy[None, :, 1], r2[None],
        z_low[None], z_high[None],
    )


def points_in_cylinders(p, xy, r, z_low, z_high) -> np.ndarray:
    """(N, C) bool: point i lies in closed cylinder j."""
    r2 = np.asarray(r, dtype=float) * np.asarray(r, dtype=float)
    return point_cylinder(_cols(p[:, None, :]), xy[None, :, 0], xy[None, :, 1], r2[None],
                          z_low[None], z_high[None])


def points_in_boxes(p, center, axes, half) -> np.ndarray:
    """(N, B) bool: point i lies in closed box j."""
    return point_box(_cols(p[:, None, :]), _cols(center[None]), _cols(axes.reshape(-1, 9)[None]),
                     _cols(half[None]))
