"""Exact path shortening, compiled, for every planner alike (the `simplify` flag).

Every candidate edge is checked with the analytic kernel (`collision.kernel.segment_hits`), so
a shortened path is free whenever the checker says so, and each accepted change replaces a piece
of the path by the straight segment between its ends, so the path never gets longer.

1. Vertex reduction, greedy: from each kept waypoint jump to the farthest later waypoint it
   sees (checked farthest first).
2. Partial shortcuts (Geraerts & Overmars 2007): two points at arc lengths s1 < s2 anywhere on
   the path, joined straight when that segment is free and shorter than the path between
   them. Unlike vertex-to-vertex shortcuts these cut corners at the obstacles, so the path
   tightens around poles and bars towards the locally shortest one. The (s1, s2) pairs come
   from an R2 low-discrepancy sequence (Roberts 2018) offset by the seed: deterministic, the
   same in compiled and plain-Python runs, and they touch no random generator.
3. Vertex reduction again (the partial shortcuts leave near-collinear points behind).

`attempts` partial shortcuts per call; the run stops early after `patience` attempts in a row
that changed nothing (the path is then as tight as these attempts can make it).
"""

from __future__ import annotations

import math

import numpy as np

from collision.compiled import compiled
from collision.kernel import segment_hits

ATTEMPTS = 300  # partial shortcuts per call
PATIENCE = 120  # stop after this many attempts in a row without a change
JUDGE_ATTEMPTS, JUDGE_PATIENCE = 60, 30  # a light shortening, to judge a path (~10 us)
_A1 = 0.7548776662466927  # 1 / g and 1 / g^2 for the plastic number g (the R2 sequence)
_A2 = 0.5698402909980532
_GAIN = 1e-9  # m: a change must shorten the path by more than this to be worth a check


@compiled(python=False)
def copy_rows(dst: np.ndarray, d0: int, src: np.ndarray, s0: int, n: int) -> None:
    """dst[d0:d0+n] = src[s0:s0+n] for (., 3) arrays, as element loops: numba's slice
    assignment compiles a shape-mismatch error path that costs ~2 s of CPU on a cold cache."""
    for i in range(n):
        for c in range(3):
            dst[d0 + i, c] = src[s0 + i, c]


@compiled(python=False)
def _dist(p: np.ndarray, i: int, q: np.ndarray, j: int) -> float:
    dx = p[i, 0] - q[j, 0]
    dy = p[i, 1] - q[j, 1]
    dz = p[i, 2] - q[j, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@compiled(python=False)
def reduce_vertices(way: np.ndarray, k: int, geo, out: np.ndarray) -> tuple[int, int]:
    """Greedy vertex reduction of way[:k] into out; returns (kept count, segment checks)."""
    checks = 0
    copy_rows(out, 0, way, 0, 1)
    m = 1
    i = 0
    while i < k - 1:
        j = i + 1
        for c in range(k - 1, i + 1, -1):  # farthest first; i + 1 is on the path already
            checks += 1
            if not segment_hits(
                way[i, 0], way[i, 1], way[i, 2], way[c, 0], way[c, 1], way[c, 2], geo
            ):
                j = c
                break
        copy_rows(out, m, way, j, 1)
        m += 1
        i = j
    return m, checks


@compiled(python=False)
def _arc(way: np.ndarray, k: int, acc: np.ndarray) -> float:
    acc[0] = 0.0
    for i in range(1, k):
        acc[i] = acc[i - 1] + _dist(way, i - 1, way, i)
    return acc[k - 1]


@compiled(python=False)
def _locate(acc: np.ndarray, k: int, s: float) -> int:
    """The segment index i (0 <= i < k - 1) with acc[i] <= s <= acc[i + 1]."""
    i = 0
    while i < k - 2 and acc[i + 1] < s:
        i += 1
    return i


@compiled(python=False)
def _point_at(way: np.ndarray, acc: np.ndarray, i: int, s: float, p: np.ndarray) -> None:
    """p[0] = the point at arc length s, on segment i."""
    seg = acc[i + 1] - acc[i]
    t = (s - acc[i]) / seg if seg > 0.0 else 0.0
    for c in range(3):
        p[0, c] = way[i, c] + t * (way[i + 1, c] - way[i, c])


@compiled(python=False)
def partial_shortcuts(
    way: np.ndarray,
    k: int,
    geo,
    attempts: int,
    patience: int,
    u: float,
    v: float,
    buf: np.ndarray,
    acc: np.ndarray,
) -> tuple[int, int]:
    """Partial shortcuts on way[:k] in place (way needs k + attempts rows); buf and acc are
    scratch of the same length. Returns (new count, segment checks)."""
    checks = 0
    idle = 0
    p1 = np.empty((1, 3), np.float64)
    p2 = np.empty((1, 3), np.float64)
    total = _arc(way, k, acc)
    for _ in range(attempts):
        if k <= 2 or idle >= patience:
            break
        idle += 1
        u += _A1
        u -= math.floor(u)
        v += _A2
        v -= math.floor(v)
        s1, s2 = (u * total, v * total) if u <= v else (v * total, u * total)
        i1 = _locate(acc, k, s1)
        i2 = _locate(acc, k, s2)
        if i1 == i2:
            continue  # both on one segment: nothing to cut
        _point_at(way, acc, i1, s1, p1)
        _point_at(way, acc, i2, s2, p2)
        old = _dist(p1, 0, way, i1 + 1) + (acc[i2] - acc[i1 + 1]) + _dist(way, i2, p2, 0)
        if not _dist(p1, 0, p2, 0) < old - _GAIN:
            continue
        checks += 1
        if segment_hits(p1[0, 0], p1[0, 1], p1[0, 2], p2[0, 0], p2[0, 1], p2[0, 2], geo):
            continue
        # way[:i1+1], p1, p2, way[i2+1:k]
        m = i1 + 1
        copy_rows(buf, 0, way, 0, m)
        copy_rows(buf, m, p1, 0, 1)
        copy_rows(buf, m + 1, p2, 0, 1)
        tail = k - (i2 + 1)
        copy_rows(buf, m + 2, way, i2 + 1, tail)
        k = m + 2 + tail
        copy_rows(way, 0, buf, 0, k)
        total = _arc(way, k, acc)
        idle = 0
    return k, checks


@compiled
def shorten_compiled(
    way: np.ndarray, geo, seed: int, attempts: int, patience: int
) -> tuple[np.ndarray, int]:
    """Steps 1-3 of the module docstring on a (K, 3) path; returns (path, segment checks)."""
    k = way.shape[0]
    if k <= 2:
        return way.copy(), 0
    cap = k + attempts + 2
    a = np.empty((cap, 3), np.float64)
    b = np.empty((cap, 3), np.float64)
    acc = np.empty(cap, np.float64)
    m, checks = reduce_vertices(way, k, geo, a)
    u = 0.5 + seed * _A1
    v = 0.5 + seed * _A2
    u -= math.floor(u)
    v -= math.floor(v)
    m, c2 = partial_shortcuts(a, m, geo, attempts, patience, u, v, b, acc)
    m, c3 = reduce_vertices(a, m, geo, b)
    return b[:m].copy(), checks + c2 + c3


def shorten(
    way: np.ndarray, world, seed: int, attempts: int = ATTEMPTS, patience: int = PATIENCE
) -> np.ndarray:
    """The shortened copy of a free (K, 3) path; its checks are added to `world.segment_checks`."""
    pts = np.ascontiguousarray(way, dtype=np.float64).reshape(-1, 3)
    out, checks = shorten_compiled(
        pts, world.geometry, int(seed) % 2**31, int(attempts), int(patience)
    )
    world.segment_checks += int(checks)
    return out
