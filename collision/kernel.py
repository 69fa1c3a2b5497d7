"""The analytic checker as one compiled kernel: segments and points against boxes, cylinders
and the arena, exact, with a bounding-box broad phase.

Every query in the project (batch, one segment from Python, OMPL's callbacks, compiled
planners) runs these functions, so there is one implementation and scalar equals batch by
construction. `NUMBA_DISABLE_JIT=1` runs the same code as plain Python.

Geometry (`geometry`, built once per `World`): a tuple of float64 arrays the planner only
passes through,
- `bounds` (P, 6): each part's bounding box (x, y, z low, then high), padded by `PAD` so
  rounding can never make the cull drop a pair the exact test would hit; rows sorted by x low,
  so a segment's loop stops at the first part whose box starts beyond the segment's;
- `params` (P, 17): kind (0 box, 1 cylinder), column (the part's index in `part_names`), then
  a box's centre, axes rows (9) and half extents, or a cylinder's axis x, y, radius², z low,
  z high;
- `arena` (6,): low, then high corner;
- `sweep` (P + 1,): the rows' x lows, then the widest box's x extent (padded): a segment's
  loop starts at the first row whose box can reach its x range (a binary search), so it visits
  only the parts whose x range is near its own (sweep and prune along x).

Cylinder: the roots of a·t² + b·t + c = 0 (p(t) = p0 + t·d on the side wall) bound the interval
of t inside the infinite cylinder (all t when a = 0 and c <= 0), the caps bound a second one
in z, and the segment hits when both meet [0, 1]; tangents count (closed shapes). This covers
caps, wholly-inside and vertical segments. Box: in the box frame, an endpoint inside, or the
segment crossing one of the six closed faces; a segment parallel to a face cannot cross it, and
one lying in the face plane has an end on the face or crosses an edge of a perpendicular face.
A point collides inside (or on) a part or outside the arena; a segment when any of its points
does. NaN coordinates are outside the arena, so they collide (and meet no part).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from collision.parts import BoxPart, CylinderPart

PAD = 1e-9  # m, bounding-box padding: far above rounding (~1e-15 m here), far below any part
BOX, CYLINDER = 0.0, 1.0


def geometry(boxes: Sequence[BoxPart], cylinders: Sequence[CylinderPart],
             arena_low: np.ndarray, arena_high: np.ndarray) -> tuple:
    """The kernel's `geo` tuple for these parts (columns: boxes first, then cylinders)."""
    rows, lows, highs = [], [], []
    for k, b in enumerate(boxes):
        lo, hi = b.aabb()
        rows.append([BOX, k, *b.center, *np.asarray(b.axes).ravel(), *b.half])
        lows.append(lo)
        highs.append(hi)
    for k, c in enumerate(cylinders):
        lo, hi = c.aabb()
        r = float(c.radius)
        rows.append([CYLINDER, len(boxes) + k, c.xy[0], c.xy[1], r * r, c.z_low, c.z_high]
                    + [0.0] * 10)
        lows.append(lo)
        highs.append(hi)
    params = np.array(rows, dtype=np.float64).reshape(-1, 17)
    bounds = np.hstack([np.array(lows, dtype=np.float64).reshape(-1, 3) - PAD,
                        np.array(highs, dtype=np.float64).reshape(-1, 3) + PAD])
    order = np.argsort(bounds[:, 0], kind="stable")
    bounds, params = np.ascontiguousarray(bounds[order]), np.ascontiguousarray(params[order])
    arena = np.concatenate([np.asarray(arena_low, np.float64), np.asarray(arena_high, np.float64)])
    reach = float(np.max(bounds[:, 3] - bounds[:, 0], initial=0.0)) + PAD
    sweep = np.append(bounds[:, 0], reach)
    return (bounds, params, arena, sweep)


@njit(cache=True, inline="always")
def _first(sweep, x):
    """The first row whose box can reach x or beyond: x low >= x - reach (binary search)."""
    n = sweep.shape[0] - 1
    lo_x = x - sweep[n]
    i, j = 0, n
    while i < j:
        m = (i + j) // 2
        if sweep[m] < lo_x:
            i = m + 1
        else:
            j = m
    return i


@njit(cache=True, inline="always")
def _crosses_face(u0, u1, v0, v1, w0, w1, hu, hv, hw):
    """The segment meets the face u = -hu or u = +hu within |v| <= hv, |w| <= hw."""
    du = u1 - u0
    if du == 0.0:
        return False  # parallel: an in-plane segment meets a perpendicular face or has an end in
    dv = v1 - v0
    dw = w1 - w0
    t = (-hu - u0) / du
    if 0.0 <= t <= 1.0 and abs(v0 + t * dv) <= hv and abs(w0 + t * dw) <= hw:
        return True
    t = (hu - u0) / du
    return 0.0 <= t <= 1.0 and abs(v0 + t * dv) <= hv and abs(w0 + t * dw) <= hw


@njit(cache=True, inline="always")
def _box_hits(ax, ay, az, bx, by, bz, p):
    """Segment a -> b meets the closed box of params row `p`."""
    x, y, z = ax - p[2], ay - p[3], az - p[4]
    qx0 = p[5] * x + p[6] * y + p[7] * z
    qy0 = p[8] * x + p[9] * y + p[10] * z
    qz0 = p[11] * x + p[12] * y + p[13] * z
    x, y, z = bx - p[2], by - p[3], bz - p[4]
    qx1 = p[5] * x + p[6] * y + p[7] * z
    qy1 = p[8] * x + p[9] * y + p[10] * z
    qz1 = p[11] * x + p[12] * y + p[13] * z
    hx, hy, hz = p[14], p[15], p[16]
    if abs(qx0) <= hx and abs(qy0) <= hy and abs(qz0) <= hz:
        return True
    if abs(qx1) <= hx and abs(qy1) <= hy and abs(qz1) <= hz:
        return True
    return (_crosses_face(qx0, qx1, qy0, qy1, qz0, qz1, hx, hy, hz)
            or _crosses_face(qy0, qy1, qz0, qz1, qx0, qx1, hy, hz, hx)
            or _crosses_face(qz0, qz1, qx0, qx1, qy0, qy1, hz, hx, hy))


@njit(cache=True, inline="always")
def _cylinder_hits(ax, ay, az, bx, by, bz, p):
    """Segment a -> b meets the closed vertical cylinder of params row `p`."""
    z_low, z_high = p[5], p[6]
    dx, dy, dz = bx - ax, by - ay, bz - az
    ox, oy = ax - p[2], ay - p[3]
    a = dx * dx + dy * dy
    c = ox * ox + oy * oy - p[4]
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
        lo, hi = -math.inf, math.inf
    else:
        return False
    if dz != 0.0:
        ta, tb = (z_low - az) / dz, (z_high - az) / dz
        if ta > tb:
            ta, tb = tb, ta
        lo, hi = max(lo, ta), min(hi, tb)
    elif not (z_low <= az <= z_high):
        return False
    return max(lo, 0.0) <= min(hi, 1.0)


@njit(cache=True, inline="always")
def part_hits(ax, ay, az, bx, by, bz, geo, k):
    """Segment a -> b meets part row `k` of `geo` (the exact test alone, no broad phase)."""
    p = geo[1][k]
    if p[0] == BOX:
        return _box_hits(ax, ay, az, bx, by, bz, p)
    return _cylinder_hits(ax, ay, az, bx, by, bz, p)


@njit(cache=True, inline="always")
def segment_hits(ax, ay, az, bx, by, bz, geo):
    """Segment a -> b collides: an endpoint outside the arena (or NaN), or it meets a part."""
    arena = geo[2]
    if not (arena[0] <= ax <= arena[3] and arena[1] <= ay <= arena[4]
            and arena[2] <= az <= arena[5] and arena[0] <= bx <= arena[3]
            and arena[1] <= by <= arena[4] and arena[2] <= bz <= arena[5]):
        return True
    bounds = geo[0]
    sx0, sx1 = (ax, bx) if ax <= bx else (bx, ax)
    sy0, sy1 = (ay, by) if ay <= by else (by, ay)
    sz0, sz1 = (az, bz) if az <= bz else (bz, az)
    for k in range(_first(geo[3], sx0), bounds.shape[0]):
        if sx1 < bounds[k, 0]:
            break  # rows are sorted by x low: no later part's box reaches the segment's
        if (sx0 > bounds[k, 3] or sy1 < bounds[k, 1] or sy0 > bounds[k, 4]
                or sz1 < bounds[k, 2] or sz0 > bounds[k, 5]):
            continue
        if part_hits(ax, ay, az, bx, by, bz, geo, k):
            return True
    return False


@njit(cache=True, inline="always")
def point_hits(x, y, z, geo):
    """Point (x, y, z) collides: outside the arena (or NaN), or inside (or on) a part."""
    arena = geo[2]
    if not (arena[0] <= x <= arena[3] and arena[1] <= y <= arena[4]
            and arena[2] <= z <= arena[5]):
        return True
    bounds, params = geo[0], geo[1]
    for k in range(_first(geo[3], x), bounds.shape[0]):
        if x < bounds[k, 0]:
            break
        if (x > bounds[k, 3] or y < bounds[k, 1] or y > bounds[k, 4]
                or z < bounds[k, 2] or z > bounds[k, 5]):
            continue
        p = params[k]
        if p[0] == BOX:
            u, v, w = x - p[2], y - p[3], z - p[4]
            if (abs(p[5] * u + p[6] * v + p[7] * w) <= p[14]
                    and abs(p[8] * u + p[9] * v + p[10] * w) <= p[15]
                    and abs(p[11] * u + p[12] * v + p[13] * w) <= p[16]):
                return True
        else:
            ox, oy = x - p[2], y - p[3]
            if ox * ox + oy * oy - p[4] <= 0.0 and p[5] <= z <= p[6]:
                return True
    return False


@njit(cache=True)
def segments_hit(p0, p1, geo):
    """(N,) bool: `segment_hits` for each p0[i] -> p1[i] ((N, 3) float64 arrays)."""
    n = p0.shape[0]
    out = np.empty(n, dtype=np.bool_)
    for i in range(n):
        out[i] = segment_hits(p0[i, 0], p0[i, 1], p0[i, 2], p1[i, 0], p1[i, 1], p1[i, 2], geo)
    return out


@njit(cache=True)
def points_hit(p, geo):
    """(N,) bool: `point_hits` for each row of p ((N, 3) float64)."""
    n = p.shape[0]
    out = np.empty(n, dtype=np.bool_)
    for i in range(n):
        out[i] = point_hits(p[i, 0], p[i, 1], p[i, 2], geo)
    return out


@njit(cache=True)
def segments_hit_parts(p0, p1, geo):
    """(N, P) bool: which parts each segment meets (columns as `part_names`; no arena)."""
    n = p0.shape[0]
    bounds, params = geo[0], geo[1]
    out = np.zeros((n, bounds.shape[0]), dtype=np.bool_)
    for i in range(n):
        ax, ay, az, bx, by, bz = p0[i, 0], p0[i, 1], p0[i, 2], p1[i, 0], p1[i, 1], p1[i, 2]
        sx0, sx1 = (ax, bx) if ax <= bx else (bx, ax)
        sy0, sy1 = (ay, by) if ay <= by else (by, ay)
        sz0, sz1 = (az, bz) if az <= bz else (bz, az)
        for k in range(_first(geo[3], sx0), bounds.shape[0]):
            if sx1 < bounds[k, 0]:
                break
            if (sx0 > bounds[k, 3] or sy1 < bounds[k, 1] or sy0 > bounds[k, 4]
                    or sz1 < bounds[k, 2] or sz0 > bounds[k, 5]):
                continue
            if part_hits(ax, ay, az, bx, by, bz, geo, k):
                out[i, int(params[k, 1])] = True
    return out
