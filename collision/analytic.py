"""Exact analytic segment tests, vectorised: N segments against all parts in one expression.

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
"""

from __future__ import annotations

import numpy as np

_CHUNK = 8192


def _chunked(fn, p0: np.ndarray, p1: np.ndarray, *args) -> np.ndarray:
    if len(p0) <= _CHUNK:
        return fn(p0, p1, *args)
    return np.concatenate(
        [fn(p0[i : i + _CHUNK], p1[i : i + _CHUNK], *args) for i in range(0, len(p0), _CHUNK)]
    )


def _cylinder_hits(p0, p1, xy, r, z_low, z_high) -> np.ndarray:
    d = p1 - p0
    dx, dy, dz = d[:, 0:1], d[:, 1:2], d[:, 2:3]
    ox = p0[:, 0:1] - xy[None, :, 0]
    oy = p0[:, 1:2] - xy[None, :, 1]
    a = dx * dx + dy * dy
    b = 2.0 * (dx * ox + dy * oy)
    c = ox * ox + oy * oy - r[None, :] ** 2
    disc = b * b - 4.0 * a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(np.maximum(disc, 0.0))
        q = -0.5 * (b + np.copysign(sq, b))  # numerically stable pair of roots: q/a and c/q
        t1 = q / a
        t2 = np.where(q != 0.0, c / q, t1)
        lo_r = np.where(a > 0.0, np.minimum(t1, t2), -np.inf)
        hi_r = np.where(a > 0.0, np.maximum(t1, t2), np.inf)
        radial = np.where(a > 0.0, disc >= 0.0, c <= 0.0)
        z0 = p0[:, 2:3]
        tz_a = (z_low[None, :] - z0) / dz
        tz_b = (z_high[None, :] - z0) / dz
        moving = dz != 0.0
        lo_z = np.where(moving, np.minimum(tz_a, tz_b), -np.inf)
        hi_z = np.where(moving, np.maximum(tz_a, tz_b), np.inf)
        axial = moving | ((z0 >= z_low[None, :]) & (z0 <= z_high[None, :]))
    lo = np.maximum(np.maximum(lo_r, lo_z), 0.0)
    hi = np.minimum(np.minimum(hi_r, hi_z), 1.0)
    return radial & axial & (lo <= hi)


def _box_hits(p0, p1, center, axes, half) -> np.ndarray:
    # local coordinates, shape (N, B, 3)
    q0 = np.einsum("bij,nbj->nbi", axes, p0[:, None, :] - center[None, :, :])
    q1 = np.einsum("bij,nbj->nbi", axes, p1[:, None, :] - center[None, :, :])
    h = half[None, :, :]
    hit = np.all(np.abs(q0) <= h, axis=2) | np.all(np.abs(q1) <= h, axis=2)
    dq = q1 - q0
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(3):
            j, m = (k + 1) % 3, (k + 2) % 3
            dk = dq[:, :, k]
            for sign in (-1.0, 1.0):
                t = (sign * h[:, :, k] - q0[:, :, k]) / dk
                ok = (dk != 0.0) & (t >= 0.0) & (t <= 1.0)
                pj = q0[:, :, j] + t * dq[:, :, j]
                pm = q0[:, :, m] + t * dq[:, :, m]
                hit |= ok & (np.abs(pj) <= h[:, :, j]) & (np.abs(pm) <= h[:, :, m])
    return hit


def cylinder_hits(p0, p1, xy, r, z_low, z_high) -> np.ndarray:
    """(N, C) bool: segment i meets closed cylinder j."""
    if len(r) == 0:
        return np.zeros((len(p0), 0), dtype=bool)
    return _chunked(_cylinder_hits, p0, p1, xy, r, z_low, z_high)


def box_hits(p0, p1, center, axes, half) -> np.ndarray:
    """(N, B) bool: segment i meets closed oriented box j."""
    if len(half) == 0:
        return np.zeros((len(p0), 0), dtype=bool)
    return _chunked(_box_hits, p0, p1, center, axes, half)


def points_in_cylinders(p, xy, r, z_low, z_high) -> np.ndarray:
    """(N, C) bool: point i lies in closed cylinder j."""
    dx = p[:, 0:1] - xy[None, :, 0]
    dy = p[:, 1:2] - xy[None, :, 1]
    z = p[:, 2:3]
    return (dx * dx + dy * dy <= r[None, :] ** 2) & (z >= z_low[None, :]) & (z <= z_high[None, :])


def points_in_boxes(p, center, axes, half) -> np.ndarray:
    """(N, B) bool: point i lies in closed box j."""
    q = np.einsum("bij,nbj->nbi", axes, p[:, None, :] - center[None, :, :])
    return np.all(np.abs(q) <= half[None, :, :], axis=2)
