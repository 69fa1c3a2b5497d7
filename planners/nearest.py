"""k nearest tree nodes, compiled: one brute-force pass over a contiguous (capacity, 3) table.

At the tree sizes a leg reaches (a few thousand nodes) a pass over the table is a few
nanoseconds per node, cheaper than keeping a KD-tree or grid up to date on every insertion.
The pass compares squared distances and keeps the k best in a small sorted buffer, so ties go
to the lower index (the node added first), as a stable sort would; distances are returned as
square roots of those squared distances.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def knn(pts: np.ndarray, n: int, x: float, y: float, z: float, k: int, idx: np.ndarray,
        dist: np.ndarray) -> int:
    """Fill idx[:m], dist[:m] with the m = min(k, n) nodes of pts[:n] nearest (x, y, z), nearest
    first (ties: lower index first); return m. `idx`, `dist` need room for k entries."""
    m = 0
    k = min(k, n)
    if k <= 0:
        return 0
    worst = math.inf  # squared distance of the k-th best so far (inf while the buffer fills)
    for i in range(n):
        dx = pts[i, 0] - x
        dy = pts[i, 1] - y
        dz = pts[i, 2] - z
        d2 = dx * dx + dy * dy + dz * dz
        if m < k or d2 < worst:
            j = m if m < k else k - 1  # slot to fill: the end, or over the current worst
            while j > 0 and dist[j - 1] > d2:  # strictly greater: equal ones stay in front
                dist[j] = dist[j - 1]
                idx[j] = idx[j - 1]
                j -= 1
            dist[j] = d2
            idx[j] = i
            if m < k:
                m += 1
            if m == k:
                worst = dist[k - 1]
    for j in range(m):
        dist[j] = math.sqrt(dist[j])
    return m
