"""The analytic checker as one compiled kernel: segments and points against boxes, cylinders
and the arena, exact, with a bounding-box broad phase.

Every query in the project (batch, one segment from Python, OMPL's callbacks, compiled
planners) runs these functions, so there is one implementation and scalar equals batch by
construction. `NUMBA_DISABLE_JIT=1` runs the same code as plain Python.

Geometry (`geometry`, built once per `World`): a tuple of float64 arrays the planner only
passes through,
- `frame` (6, P + 2): one column per part, sorted by x low: its bounding box (x, y, z low, then
  high), padded by `PAD` so rounding can never make the cull drop a pair the exact test would
  hit; then the box around all parts' boxes (the scene), then the arena;
- `params` (P, 17), row k for column k: kind (0 box, 1 cylinder), column (the part's index in
  `part_names`), then a box's centre, axes rows (9) and half extents, or a cylinder's axis
  x, y, radius², z low, z high.
Two arrays, not more: numba passes every array to a compiled function as a struct of a dozen
words, so each array argument costs on every call.

Broad phase, per segment: the segment's bounding box against the scene's (a third of short random
segments in an arena fly above every part), then against every part's box at once, as a
branch-free count the compiler vectorises (most segments meet none: no branch to mispredict);
only when some box is met, the parts in x order, each box tested again before its exact test,
stopping at the first part whose box starts beyond the segment's. The per-segment test is
inlined (numba `inline="always"`) into the batch loops, which, like it, run without reference
counting. (Forest, short segments, same process, CPU time: 28 M/s, against 22.4 M/s for a sweep
along x with a binary-searched start and 23.4 M/s for this broad phase over four arrays with
the per-segment test called, not inlined. A uniform (x, y) grid, a segment within one block of
2 x 2 cells counting only that block's boxes, gave 1.23-1.31x on forest short segments, nothing
on the other tracks (their blocks hold a third or more of the parts), long segments 3-6% slower
and +0.5-0.9 s CPU of cold compile, so it is not used: reading a
segment, the arena and scene tests and the exact tests already take about half of its 36 ns.)

Cylinder: the roots of a·t² + b·t + c = 0 (p(t) = p0 + t·d on the side wall) bound the interval
of t inside the infinite cylinder (all t when a = 0 and c <= 0), the caps bound a second one
in z, and the segment hits when both meet [0, 1]; tangents count (closed shapes). This covers
caps, wholly-inside and vertical segments. Box: in the box frame, an endpoint inside, or the
segment crossing one of the six closed faces; a segment parallel to a face cannot cross it, and
one lying in the face plane has an end on the face or crosses an edge of a perpendicular face.
A point collides inside (or on) a part or outside the arena; a segment when any of its points
does. A NaN coordinate is outside the arena, so its point or segment collides (and, its
bounding box meeting no part's, meets no part).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from collision.compiled import compiled
from collision.parts import BoxPart, CylinderPart

# The functions that only read arrays compile without reference counting (numba's `_nrt`
# option): numba's reference counts on the geometry arrays, taken on every call and on every
# row view, cost more than the tests themselves (forest, short segments: 11 -> 18 M/s batch).
_reader = compiled(_nrt=False)
_inner = compiled(_nrt=False, python=False)  # called from compiled code only
# the per-segment tests, inlined into the batch loops
_inlined = compiled(_nrt=False, python=False, inline="always")

PAD = 1e-9  # m, bounding-box padding: far above rounding (~1e-15 m here), far below any part
BOX, CYLINDER = 0.0, 1.0


def geometry(
    boxes: Sequence[BoxPart],
    cylinders: Sequence[CylinderPart],
    arena_low: np.ndarray,
    arena_high: np.ndarray,
) -> tuple:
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
        rows.append(
            [CYLINDER, len(boxes) + k, c.xy[0], c.xy[1], r * r, c.z_low, c.z_high] + [0.0] * 10
        )
        lows.append(lo)
        highs.append(hi)
    params = np.array(rows, dtype=np.float64).reshape(-1, 17)
    bounds = np.hstack(
        [
            np.array(lows, dtype=np.float64).reshape(-1, 3) - PAD,
            np.array(highs, dtype=np.float64).reshape(-1, 3) + PAD,
        ]
    )
    order = np.argsort(bounds[:, 0], kind="stable")
    bounds, params = bounds[order], np.ascontiguousarray(params[order])
    arena = np.concatenate([np.asarray(arena_low, np.float64), np.asarray(arena_high, np.float64)])
    if len(bounds):
        scene = np.concatenate([bounds[:, :3].min(axis=0), bounds[:, 3:].max(axis=0)])
    else:  # no parts: every box misses it
        scene = np.array([np.inf, np.inf, np.inf, -np.inf, -np.inf, -np.inf])
    frame = np.hstack([bounds.T, scene.reshape(6, 1), arena.reshape(6, 1)])
    return (np.ascontiguousarray(frame), params)


@_inner
def _meets_box(sx0, sx1, sy0, sy1, sz0, sz1, b, k):
    """The segment's bounding box meets part k's (column k of `frame`); NaN meets none."""
    return (
        (sx1 >= b[0, k])
        & (sx0 <= b[3, k])
        & (sy1 >= b[1, k])
        & (sy0 <= b[4, k])
        & (sz1 >= b[2, k])
        & (sz0 <= b[5, k])
    )


@_inner
def _any_box(sx0, sx1, sy0, sy1, sz0, sz1, frame):
    """The segment's bounding box meets some part's: the scene's box, then all at once."""
    n = frame.shape[1] - 2
    if not _meets_box(sx0, sx1, sy0, sy1, sz0, sz1, frame, n):
        return False
    met = 0
    for k in range(n):
        met += _meets_box(sx0, sx1, sy0, sy1, sz0, sz1, frame, k)
    return met > 0


@_inner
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


@_inner
def _box_hits(ax, ay, az, bx, by, bz, p, k):
    """Segment a -> b meets the closed box of params row `k`."""
    x, y, z = ax - p[k, 2], ay - p[k, 3], az - p[k, 4]
    qx0 = p[k, 5] * x + p[k, 6] * y + p[k, 7] * z
    qy0 = p[k, 8] * x + p[k, 9] * y + p[k, 10] * z
    qz0 = p[k, 11] * x + p[k, 12] * y + p[k, 13] * z
    x, y, z = bx - p[k, 2], by - p[k, 3], bz - p[k, 4]
    qx1 = p[k, 5] * x + p[k, 6] * y + p[k, 7] * z
    qy1 = p[k, 8] * x + p[k, 9] * y + p[k, 10] * z
    qz1 = p[k, 11] * x + p[k, 12] * y + p[k, 13] * z
    hx, hy, hz = p[k, 14], p[k, 15], p[k, 16]
    if abs(qx0) <= hx and abs(qy0) <= hy and abs(qz0) <= hz:
        return True
    if abs(qx1) <= hx and abs(qy1) <= hy and abs(qz1) <= hz:
        return True
    return (
        _crosses_face(qx0, qx1, qy0, qy1, qz0, qz1, hx, hy, hz)
        or _crosses_face(qy0, qy1, qz0, qz1, qx0, qx1, hy, hz, hx)
        or _crosses_face(qz0, qz1, qx0, qx1, qy0, qy1, hz, hx, hy)
    )


@_inner
def _cylinder_hits(ax, ay, az, bx, by, bz, p, k):
    """Segment a -> b meets the closed vertical cylinder of params row `k`."""
    z_low, z_high = p[k, 5], p[k, 6]
    dx, dy, dz = bx - ax, by - ay, bz - az
    ox, oy = ax - p[k, 2], ay - p[k, 3]
    a = dx * dx + dy * dy
    c = ox * ox + oy * oy - p[k, 4]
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
        lo = ta if ta > lo else lo  # max, min as conditionals: no builtin overload to compile
        hi = tb if tb < hi else hi
    elif not (z_low <= az <= z_high):
        return False
    return (0.0 if 0.0 > lo else lo) <= (1.0 if 1.0 < hi else hi)


@_inner
def _part_hits(ax, ay, az, bx, by, bz, params, k):
    if params[k, 0] == BOX:
        return _box_hits(ax, ay, az, bx, by, bz, params, k)
    return _cylinder_hits(ax, ay, az, bx, by, bz, params, k)


@_inlined
def _segment_hits(ax, ay, az, bx, by, bz, frame, params):
    arena = frame.shape[1] - 1
    if not (
        _meets_box(ax, ax, ay, ay, az, az, frame, arena)
        and _meets_box(bx, bx, by, by, bz, bz, frame, arena)
    ):
        return True  # an endpoint outside the arena, or NaN
    sx0, sx1 = (ax, bx) if ax <= bx else (bx, ax)
    sy0, sy1 = (ay, by) if ay <= by else (by, ay)
    sz0, sz1 = (az, bz) if az <= bz else (bz, az)
    if not _any_box(sx0, sx1, sy0, sy1, sz0, sz1, frame):
        return False
    for k in range(frame.shape[1] - 2):
        if sx1 < frame[0, k]:
            break  # parts are sorted by x low: no later part's box reaches the segment's
        if _meets_box(sx0, sx1, sy0, sy1, sz0, sz1, frame, k) and _part_hits(
            ax, ay, az, bx, by, bz, params, k
        ):
            return True
    return False


@_inlined
def _point_hits(x, y, z, frame, params):
    if not _meets_box(x, x, y, y, z, z, frame, frame.shape[1] - 1):
        return True  # outside the arena, or NaN
    if not _any_box(x, x, y, y, z, z, frame):
        return False
    p = params
    for k in range(frame.shape[1] - 2):
        if x < frame[0, k]:
            break
        if not _meets_box(x, x, y, y, z, z, frame, k):
            continue
        if p[k, 0] == BOX:
            u, v, w = x - p[k, 2], y - p[k, 3], z - p[k, 4]
            if (
                abs(p[k, 5] * u + p[k, 6] * v + p[k, 7] * w) <= p[k, 14]
                and abs(p[k, 8] * u + p[k, 9] * v + p[k, 10] * w) <= p[k, 15]
                and abs(p[k, 11] * u + p[k, 12] * v + p[k, 13] * w) <= p[k, 16]
            ):
                return True
        else:
            ox, oy = x - p[k, 2], y - p[k, 3]
            if ox * ox + oy * oy - p[k, 4] <= 0.0 and p[k, 5] <= z <= p[k, 6]:
                return True
    return False


@_inner
def _segments_into(p0, p1, frame, params, out):
    for i in range(p0.shape[0]):
        out[i] = _segment_hits(
            p0[i, 0], p0[i, 1], p0[i, 2], p1[i, 0], p1[i, 1], p1[i, 2], frame, params
        )


@_inner
def _points_into(p, frame, params, out):
    for i in range(p.shape[0]):
        out[i] = _point_hits(p[i, 0], p[i, 1], p[i, 2], frame, params)


@_inner
def _parts_into(p0, p1, frame, params, out):
    for i in range(p0.shape[0]):
        ax, ay, az, bx, by, bz = p0[i, 0], p0[i, 1], p0[i, 2], p1[i, 0], p1[i, 1], p1[i, 2]
        sx0, sx1 = (ax, bx) if ax <= bx else (bx, ax)
        sy0, sy1 = (ay, by) if ay <= by else (by, ay)
        sz0, sz1 = (az, bz) if az <= bz else (bz, az)
        if not _any_box(sx0, sx1, sy0, sy1, sz0, sz1, frame):
            continue
        for k in range(frame.shape[1] - 2):
            if sx1 < frame[0, k]:
                break
            if _meets_box(sx0, sx1, sy0, sy1, sz0, sz1, frame, k) and _part_hits(
                ax, ay, az, bx, by, bz, params, k
            ):
                out[i, int(params[k, 1])] = True


# ---- the public kernel: one segment, one point, one part; batches of each ----------------------
@_reader
def segment_hits(ax, ay, az, bx, by, bz, geo):
    """Segment a -> b collides: an endpoint outside the arena (or NaN), or it meets a part."""
    return _segment_hits(ax, ay, az, bx, by, bz, geo[0], geo[1])


@_reader
def point_hits(x, y, z, geo):
    """Point (x, y, z) collides: outside the arena (or NaN), or inside (or on) a part."""
    return _point_hits(x, y, z, geo[0], geo[1])


@_reader
def part_hits(ax, ay, az, bx, by, bz, geo, k):
    """Segment a -> b meets the part in row `k` of `geo` (the exact test alone: no broad phase,
    no arena), so tests can hold the broad phase to it."""
    return _part_hits(ax, ay, az, bx, by, bz, geo[1], k)


@compiled
def segments_hit(p0, p1, geo):
    """(N,) bool: `segment_hits` for each p0[i] -> p1[i] ((N, 3) float64 arrays)."""
    out = np.empty(p0.shape[0], dtype=np.bool_)
    _segments_into(p0, p1, geo[0], geo[1], out)
    return out


@compiled
def points_hit(p, geo):
    """(N,) bool: `point_hits` for each row of p ((N, 3) float64)."""
    out = np.empty(p.shape[0], dtype=np.bool_)
    _points_into(p, geo[0], geo[1], out)
    return out


@compiled
def segments_hit_parts(p0, p1, geo):
    """(N, P) bool: which parts each segment meets (columns as `part_names`; no arena)."""
    out = np.zeros((p0.shape[0], geo[1].shape[0]), dtype=np.bool_)
    _parts_into(p0, p1, geo[0], geo[1], out)
    return out
