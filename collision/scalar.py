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


def _local(p, c, axes) -> tuple[float, float, float]:
    x, y, z = p[0] - c[0], p[1] - c[1], p[2] - c[2]
    (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = axes
    return a0 * x + a1 * y + a2 * z, b0 * x + b1 * y + b2 * z, c0 * x + c1 * y + c2 * z


def _crosses_face(u0, u1, v0, v1, w0, w1, hu, hv, hw) -> bool:
    """The segment meets the face u = -hu or u = +hu within |v| <= hv, |w| <= hw."""
    du = u1 - u0
    if du == 0.0:
        return False  # parallel: an in-plane segment meets a perpendicular face or has an end in
    dv, dw = v1 - v0, w1 - w0
    for face in (-hu, hu):
        t = (face - u0) / du
        if 0.0 <= t <= 1.0 and abs(v0 + t * dv) <= hv and abs(w0 + t * dw) <= hw:
            return True
    return False


def segment_hits_box(p0, p1, c, axes, h) -> bool:
    qx0, qy0, qz0 = _local(p0, c, axes)
    qx1, qy1, qz1 = _local(p1, c, axes)
    hx, hy, hz = h
    if (abs(qx0) <= hx and abs(qy0) <= hy and abs(qz0) <= hz) or (
        abs(qx1) <= hx and abs(qy1) <= hy and abs(qz1) <= hz
    ):
        return True
    return (
        _crosses_face(qx0, qx1, qy0, qy1, qz0, qz1, hx, hy, hz)
        or _crosses_face(qy0, qy1, qz0, qz1, qx0, qx1, hy, hz, hx)
        or _crosses_face(qz0, qz1, qx0, qx1, qy0, qy1, hz, hx, hy)
    )
