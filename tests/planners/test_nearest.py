"""k-nearest: the compiled pass agrees with a full stable sort (ties to the lower index)."""

from __future__ import annotations

import numpy as np
import pytest

from planners.nearest import knn


@pytest.mark.parametrize("n", [1, 5, 200, 900])
def test_knn_matches_a_full_sort(n) -> None:
    rng = np.random.default_rng(n)
    pts = rng.uniform(-3.0, 3.0, (n + 7, 3))  # rows past n are never looked at
    idx = np.empty(64, np.int64)
    dist = np.empty(64)
    for x in rng.uniform(-3.5, 3.5, (25, 3)):
        true = np.sqrt(((pts[:n] - x) ** 2).sum(axis=1))
        order = np.argsort(((pts[:n] - x) ** 2).sum(axis=1), kind="stable")
        for k in (1, 7, 40):
            m = knn(pts, n, x[0], x[1], x[2], k, idx, dist)
            assert m == min(k, n)
            assert idx[:m].tolist() == order[:m].tolist()
            np.testing.assert_allclose(dist[:m], true[order[:m]], atol=1e-12)


def test_ties_go_to_the_lower_index() -> None:
    pts = np.array([[1.0, 0, 0], [0, 1.0, 0], [-1.0, 0, 0], [0, 0, 2.0], [0, -1.0, 0]])
    idx = np.empty(8, np.int64)
    dist = np.empty(8)
    assert knn(pts, 5, 0.0, 0.0, 0.0, 3, idx, dist) == 3
    assert idx[:3].tolist() == [0, 1, 2] and dist[:3].tolist() == [1.0, 1.0, 1.0]
    assert knn(pts, 5, 0.0, 0.0, 0.0, 5, idx, dist) == 5
    assert idx[:5].tolist() == [0, 1, 2, 4, 3]
