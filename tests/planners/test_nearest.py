"""NearIndex: nearest and k-nearest agree with a full sort, below and above the brute-force limit
(KD-tree plus buffer), and `knn` given `nearest`'s distances answers as without them."""

from __future__ import annotations

import numpy as np
import pytest

from planners.nearest import NearIndex


@pytest.mark.parametrize("n", [1, 5, 200, 300, 900])
def test_nearest_and_knn_match_a_full_sort(n) -> None:
    rng = np.random.default_rng(n)
    index = NearIndex(3, capacity=4, brute_limit=400, max_buffer=64)  # grows; tree above 400
    pts = rng.uniform(-3.0, 3.0, (n, 3))
    for p in pts:
        index.add(p)
    assert index.n == n and (n > 400) == (index._tree is not None)
    for x in rng.uniform(-3.5, 3.5, (25, 3)):
        true = np.linalg.norm(pts - x, axis=1)
        order = np.argsort(true, kind="stable")
        i0, d0, dists = index.nearest(x)
        assert i0 == order[0] and d0 == pytest.approx(true[order[0]], abs=1e-12)
        for k in (1, 7, 40):
            idx, dist = index.knn(x, k)
            kk = min(k, n)
            assert idx.tolist() == order[:kk].tolist()
            np.testing.assert_allclose(dist, true[order[:kk]], atol=1e-12)
            assert np.all(np.diff(dist) >= 0.0)
            if dists is not None:  # brute force: the reused pass gives the same answer
                idx2, dist2 = index.knn(x, k, dists)
                assert idx2.tolist() == idx.tolist() and np.array_equal(dist2, dist)
