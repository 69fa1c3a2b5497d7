"""k nearest tree nodes, compiled: a uniform grid of per-cell node lists, searched ring by ring.

A tree node is filed in the cell holding it (a linked list per cell: `head[cell]`, then
`link[node]`); a query visits the cells at Chebyshev distance 0, 1, 2, ... from its own cell and
stops once the k-th best distance is below the distance to any cell not visited yet; a cell
of a ring that lies wholly beyond the k-th best found so far is skipped. At the
sizes a leg reaches (thousands of nodes in a few cubic metres) that is a few dozen cells and a
few hundred nodes instead of a pass over all of them (k-nearest measured 1.7x faster at 1,000
nodes, 2.5x at 2,000, 2.6x at 5,000; up to `BRUTE_N` nodes a single pass over all of them is
cheaper, and is used).
Candidates are ranked by (squared distance, index), so the answer is exactly that of
a stable sort of all nodes by distance (`knn_brute`, the reference the tests hold it to):
ties go to the lower index, whatever order the cells are visited in.

The planner builds the grid when the tree outgrows `BRUTE_N` nodes, sized for ~`DENSITY`
nodes per cell, and rebuilds it whenever the tree has doubled since (O(1) amortised per node),
so the cost per query stays nearly flat as the tree grows.
"""

from __future__ import annotations

import math

import numpy as np

from collision.compiled import compiled
from collision.track import DEFAULT_DIMS

DENSITY = 2.5  # nodes per cell the grid is sized for (measured best at 300-5,000 nodes)
SLACK = 1.0 + 1e-9  # a cell is skipped only when clearly beyond the k-th best (rounding)
BRUTE_N = 256  # up to this many nodes one pass over all of them is cheaper than the rings
MIN_CELL = 0.02  # m: never finer than this


@compiled(python=False)
def _offer(d2: float, i: int, idx: np.ndarray, dist: np.ndarray, m: int, k: int) -> int:
    """Insert (d2, i) into the sorted k-best buffer idx/dist[:m]; return the new m."""
    if m == k and (d2 > dist[k - 1] or (d2 == dist[k - 1] and i > idx[k - 1])):
        return m
    j = m if m < k else k - 1
    while j > 0 and (dist[j - 1] > d2 or (dist[j - 1] == d2 and idx[j - 1] > i)):
        dist[j] = dist[j - 1]
        idx[j] = idx[j - 1]
        j -= 1
    dist[j] = d2
    idx[j] = i
    return m + 1 if m < k else m


@compiled
def knn_brute(
    pts: np.ndarray, n: int, x: float, y: float, z: float, k: int, idx: np.ndarray, dist: np.ndarray
) -> int:
    """Fill idx[:m], dist[:m] with the m = min(k, n) nodes of pts[:n] nearest (x, y, z), nearest
    first (ties: lower index first); return m. One pass over all nodes."""
    if k > n:
        k = n
    m = 0
    for i in range(n):
        dx = pts[i, 0] - x
        dy = pts[i, 1] - y
        dz = pts[i, 2] - z
        m = _offer(dx * dx + dy * dy + dz * dz, i, idx, dist, m, k)
    for j in range(m):
        dist[j] = math.sqrt(dist[j])
    return m


@compiled
def grid_for(lo: np.ndarray, hi: np.ndarray, n: int, dims: int) -> tuple[np.ndarray, np.ndarray]:
    """(frame, shape) of a grid over the box lo..hi sized for n nodes, ~`DENSITY` per cell:
    frame = (x0, y0, z0, cell), shape = cells per axis; with dims = 2 (nodes on one plane)
    one layer of cells."""
    if dims == 2:
        cell = math.sqrt((hi[0] - lo[0]) * (hi[1] - lo[1]) * DENSITY / n)
    else:
        cell = ((hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]) * DENSITY / n) ** (1 / 3)
    return grid_new(lo, hi, MIN_CELL if MIN_CELL > cell else cell, dims)


@compiled
def grid_new(
    lo: np.ndarray, hi: np.ndarray, cell: float, dims: int = DEFAULT_DIMS
) -> tuple[np.ndarray, np.ndarray]:
    """(frame, shape) of a grid of `cell`-metre cells over the box lo..hi (see `grid_for`)."""
    frame = np.empty(4, np.float64)
    shape = np.empty(3, np.int64)
    for a in range(3):
        frame[a] = lo[a]
        c = math.ceil((hi[a] - lo[a]) / cell)
        shape[a] = c if c > 1 else 1
    if dims == 2:
        shape[2] = 1
    frame[3] = cell
    return frame, shape


@compiled(python=False)
def _cell(frame: np.ndarray, shape: np.ndarray, v: float, a: int) -> int:
    c = math.floor((v - frame[a]) / frame[3])
    if c < 0:
        return 0
    return c if c < shape[a] else shape[a] - 1


@compiled(python=False)
def grid_add(
    frame: np.ndarray,
    shape: np.ndarray,
    head: np.ndarray,
    link: np.ndarray,
    pts: np.ndarray,
    i: int,
) -> None:
    """File node i (its point pts[i]) in its cell."""
    c = (_cell(frame, shape, pts[i, 0], 0) * shape[1] + _cell(frame, shape, pts[i, 1], 1)) * shape[
        2
    ] + _cell(frame, shape, pts[i, 2], 2)
    link[i] = head[c]
    head[c] = i


@compiled
def grid_fill(
    frame: np.ndarray, shape: np.ndarray, pts: np.ndarray, n: int, link: np.ndarray
) -> np.ndarray:
    """The cell heads of a grid holding nodes 0..n-1 (their links written into `link`)."""
    head = np.empty(shape[0] * shape[1] * shape[2], np.int64)
    for c in range(head.shape[0]):
        head[c] = -1
    for i in range(n):
        grid_add(frame, shape, head, link, pts, i)
    return head


@compiled(python=False)
def _gap(v: float, low: float, h: float) -> float:
    """Squared distance from coordinate v to the interval [low, low + h] (0 inside)."""
    if v < low:
        return (low - v) * (low - v)
    if v > low + h:
        return (v - low - h) * (v - low - h)
    return 0.0


@compiled
def grid_knn(
    frame: np.ndarray,
    shape: np.ndarray,
    head: np.ndarray,
    link: np.ndarray,
    pts: np.ndarray,
    n: int,
    x: float,
    y: float,
    z: float,
    k: int,
    idx: np.ndarray,
    dist: np.ndarray,
) -> int:
    """As `knn_brute` (the same answer), by rings of grid cells around (x, y, z); up to
    `BRUTE_N` nodes by `knn_brute` itself (a sparse grid costs more in empty cells)."""
    if n <= BRUTE_N:
        return knn_brute(pts, n, x, y, z, k, idx, dist)
    if k > n:
        k = n
    if k <= 0:
        return 0
    q = (x, y, z)
    cx = _cell(frame, shape, x, 0)
    cy = _cell(frame, shape, y, 1)
    cz = _cell(frame, shape, z, 2)
    h = frame[3]
    m = 0
    r = 0
    while True:
        i0 = cx - r if cx > r else 0  # the block c - r .. c + r, clipped to the grid
        i1 = cx + r if cx + r < shape[0] else shape[0] - 1
        j0 = cy - r if cy > r else 0
        j1 = cy + r if cy + r < shape[1] else shape[1] - 1
        k0 = cz - r if cz > r else 0
        k1 = cz + r if cz + r < shape[2] else shape[2] - 1
        for i in range(i0, i1 + 1):
            on_i = i == cx - r or i == cx + r
            gx = _gap(x, frame[0] + i * h, h)
            for j in range(j0, j1 + 1):
                on_ij = on_i or j == cy - r or j == cy + r
                gxy = gx + _gap(y, frame[1] + j * h, h)
                for kk in range(k0, k1 + 1):
                    if not (on_ij or kk == cz - r or kk == cz + r):
                        continue  # inside the shell: visited in an earlier ring
                    gz = _gap(z, frame[2] + kk * h, h) if shape[2] > 1 else 0.0  # 2D: one layer
                    if m == k and gxy + gz > dist[k - 1] * SLACK:
                        continue  # the whole cell lies beyond the k-th best so far
                    v = head[(i * shape[1] + j) * shape[2] + kk]
                    while v >= 0:
                        dx = pts[v, 0] - x
                        dy = pts[v, 1] - y
                        dz = pts[v, 2] - z
                        d2 = dx * dx + dy * dy + dz * dz
                        if m < k or d2 <= dist[k - 1]:
                            m = _offer(d2, v, idx, dist, m, k)
                        v = link[v]
        # distance from the query to the nearest cell outside the visited block
        gap = math.inf
        for a, c in ((0, cx), (1, cy), (2, cz)):
            if c - r > 0:
                g = q[a] - (frame[a] + (c - r) * h)
                gap = g if g < gap else gap
            if c + r < shape[a] - 1:
                g = frame[a] + (c + r + 1) * h - q[a]
                gap = g if g < gap else gap
        if gap == math.inf:
            break  # the whole grid is visited
        gap -= 1e-9  # rounding of the cell boundaries can never let a nearer node hide
        if m == k and gap > 0.0 and dist[k - 1] < gap * gap:
            break
        r += 1
    for j in range(m):
        dist[j] = math.sqrt(dist[j])
    return m
