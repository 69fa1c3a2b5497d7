"""The analytic tests for one segment at a time, in plain Python floats.

OMPL asks about one motion per callback; NumPy's per-call overhead (microseconds per operation)
would dominate there, so this path does the same mathematics as `collision.analytic` on floats,
after culling parts whose bounding box the segment's bounding box misses.
"""

from __future__ import annotations

import math

INF = math.inf


def segment_hits_cylinder(p0, p1, cx, cy, r2, z_low, z_high) -> bool:
    x0, y0, z0 = p0
    dx, dy, dz = p1[0] - x0, p1[1] - y0, p1[2] - z0
    ox, oy = x0 - cx, y0 - cy
    a = dx * dx + dy * dy
    c = ox * ox + oy * oy - r2
    if a > 0.0:
        b = 2.0 * (dx * ox + dy * oy)
        disc = b * b - 4.0 * a * c
        if disc < 0.0:
            return False
        q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
        t1 = q / a
        t2 = c / q if q != 0.0 else t1
        lo, hi = (t1, t2) if t1 <= t2 else (t2, t1)
    elif c <= 0.0:
        lo, hi = -INF, INF
    else:
        return False
    if dz != 0.0:
        ta, tb = (z_low - z0) / dz, (z_high - z0) / dz
        if ta > tb:
            ta, tb = tb, ta
        lo, hi = max(lo, ta), min(hi, tb)
    elif not (z_low <= z0 <= z_high):
        return False
    return max(lo, 0.0) <= min(hi, 1.0)


def _local(p, c, axes):
    x, y, z = p[0] - c[0], p[1] - c[1], p[2] - c[2]
    return tuple(ax[0] * x + ax[1] * y + ax[2] * z for ax in axes)


def segment_hits_box(p0, p1, c, axes, h) -> bool:
    q0 = _local(p0, c, axes)
    q1 = _local(p1, c, axes)
    if all(abs(q0[k]) <= h[k] for k in range(3)) or all(abs(q1[k]) <= h[k] for k in range(3)):
        return True
    for k in range(3):
        dk = q1[k] - q0[k]
        if dk == 0.0:
            continue
        j, m = (k + 1) % 3, (k + 2) % 3
        for face in (-h[k], h[k]):
            t = (face - q0[k]) / dk
            if 0.0 <= t <= 1.0:
                pj = q0[j] + t * (q1[j] - q0[j])
                pm = q0[m] + t * (q1[m] - q0[m])
                if abs(pj) <= h[j] and abs(pm) <= h[m]:
                    return True
    return False
