"""Nearest neighbours over a growing point set without rescanning every node per query.

Points live in one preallocated array. Below `brute_limit` points a single vectorised distance
pass is cheapest (scipy's KD-tree query has a fixed cost of ~45 us here, a pass over 1,500
points ~30 us); `nearest` returns that pass for `knn` to reuse. Above it, a
`scipy.spatial.cKDTree` covers the first points and a short linear buffer the ones added since;
the tree is rebuilt when the buffer outgrows a fraction of it (amortised O(log n) per
insertion), so each query costs one tree query plus a scan of at most `max_buffer` points.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

_SORT_ALL = 256  # up to this many points, knn sorts all distances


class NearIndex:
    def __init__(self, dim: int = 3, capacity: int = 1024, brute_limit: int = 1536,
                 max_buffer: int = 384) -> None:
        self.pts = np.empty((capacity, dim))
        self.n = 0
        self.brute_limit = brute_limit
        self.max_buffer = max_buffer
        self._tree: cKDTree | None = None
        self._n_tree = 0

    def add(self, p: np.ndarray) -> int:
        if self.n == len(self.pts):
            grown = np.empty((2 * len(self.pts), self.pts.shape[1]))
            grown[: self.n] = self.pts[: self.n]
            self.pts = grown
        self.pts[self.n] = p
        self.n += 1
        if self.n > self.brute_limit and (
            self.n - self._n_tree > min(self.max_buffer, max(64, self._n_tree // 4))
        ):
            self._tree = cKDTree(self.pts[: self.n].copy(), balanced_tree=False,
                                 compact_nodes=False)
            self._n_tree = self.n
        return self.n - 1

    def nearest(self, x: np.ndarray) -> tuple[int, float, np.ndarray | None]:
        """(index, distance) of the nearest point, plus, below `brute_limit`, the distances to
        every point, which `knn(x, k, dists)` reuses (a planner that does not steer the sample
        then needs one pass over the points, not two)."""
        if self._tree is None:
            d = self.pts[: self.n] - x
            dist = np.sqrt(np.einsum("ij,ij->i", d, d))
            i = int(dist.argmin())
            return i, float(dist[i]), dist
        idx, dist = self.knn(x, 1)
        return int(idx[0]), float(dist[0]), None

    def knn(self, x: np.ndarray, k: int,
            dists: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(indices, distances) of the min(k, n) nearest points, nearest first; `dists` are
        `nearest(x)`'s distances to every point, if the caller has them."""
        k = min(k, self.n)
        if self._tree is None:
            if dists is None:
                d = self.pts[: self.n] - x
                dist = np.sqrt(np.einsum("ij,ij->i", d, d))
            else:
                dist = dists
            if self.n <= _SORT_ALL:  # one sort beats partition + sort on few points
                order = np.argsort(dist, kind="stable")[:k]
                return order, dist[order]
            idx = np.argpartition(dist, k - 1)[:k] if k < self.n else np.arange(self.n)
        else:
            kt = min(k, self._n_tree)
            td, ti = self._tree.query(x, k=kt)
            td, ti = np.atleast_1d(td), np.atleast_1d(ti)
            if self.n > self._n_tree:
                d = self.pts[self._n_tree : self.n] - x
                bd = np.sqrt(np.einsum("ij,ij->i", d, d))
                dist = np.concatenate([td, bd])
                allidx = np.concatenate([ti, np.arange(self._n_tree, self.n)])
            else:
                dist, allidx = td, ti
            if len(dist) > k:
                sel = np.argpartition(dist, k - 1)[:k]
                dist, allidx = dist[sel], allidx[sel]
            order = np.argsort(dist, kind="stable")
            return allidx[order], dist[order]
        dist = dist[idx]
        order = np.argsort(dist, kind="stable")
        return idx[order], dist[order]
