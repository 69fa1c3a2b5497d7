"""k-nearest: the brute-force pass agrees with a full stable sort (ties to the lower index), and
the grid search gives exactly the brute-force answer, at every grid refinement."""

from __future__ import annotations

import numpy as np
import pytest

from planners.nearest import grid_fill, grid_for, grid_knn, grid_new, knn_brute

LO, HI = np.array([-3.5, -3.5, 0.0]), np.array([3.5, 3.5, 2.0])


@pytest.mark.parametrize("n", [1, 5, 200, 900])
def test_brute_matches_a_full_sort(n) -> None:
    rng = np.random.default_rng(n)
    pts = rng.uniform(LO, HI, (n + 7, 3))  # rows past n are never looked at
    idx = np.empty(64, np.int64)
    dist = np.empty(64)
    for x in rng.uniform(LO, HI, (25, 3)):
        d2 = ((pts[:n] - x) ** 2).sum(axis=1)
        order = np.argsort(d2, kind="stable")
        for k in (1, 7, 40):
            m = knn_brute(pts, n, x[0], x[1], x[2], k, idx, dist)
            assert m == min(k, n)
            assert idx[:m].tolist() == order[:m].tolist()
            np.testing.assert_allclose(dist[:m], np.sqrt(d2[order[:m]]), atol=1e-12)


@pytest.mark.parametrize("cell", [2.0, 0.5, 0.13])
@pytest.mark.parametrize("n", [30, 300, 1500])  # up to BRUTE_N nodes it is brute force
def test_grid_gives_the_brute_force_answer(n, cell) -> None:
    """At fixed cell sizes, coarse to fine (0.13 m: mostly empty cells)."""
    rng = np.random.default_rng(7 * n)
    pts = rng.uniform(LO, HI, (n, 3))
    pts[n // 2 :, 2] = 1.0  # a layer, as a 2D plan makes, and exact ties along it
    pts[-1] = pts[0]
    link = np.empty(n, np.int64)
    frame, shape = grid_new(LO, HI, cell)
    head = grid_fill(frame, shape, pts, n, link)
    a_idx, b_idx = np.empty(64, np.int64), np.empty(64, np.int64)
    a_d, b_d = np.empty(64), np.empty(64)
    queries = np.vstack([rng.uniform(LO, HI, (40, 3)), pts[:5], [LO, HI]])
    for x in queries[:: 1 if n < 1000 else 3]:
        for k in (1, 9, 33):
            m = grid_knn(frame, shape, head, link, pts, n, x[0], x[1], x[2], k, a_idx, a_d)
            assert m == knn_brute(pts, n, x[0], x[1], x[2], k, b_idx, b_d)
            assert a_idx[:m].tolist() == b_idx[:m].tolist()
            assert a_d[:m].tolist() == b_d[:m].tolist()


def test_ties_go_to_the_lower_index() -> None:
    pts = np.array([[1.0, 0, 0], [0, 1.0, 0], [-1.0, 0, 0], [0, 0, 2.0], [0, -1.0, 0]])
    idx = np.empty(8, np.int64)
    dist = np.empty(8)
    assert knn_brute(pts, 5, 0.0, 0.0, 0.0, 3, idx, dist) == 3
    assert idx[:3].tolist() == [0, 1, 2] and dist[:3].tolist() == [1.0, 1.0, 1.0]
    assert knn_brute(pts, 5, 0.0, 0.0, 0.0, 5, idx, dist) == 5
    assert idx[:5].tolist() == [0, 1, 2, 4, 3]


@pytest.mark.parametrize("dims", [2, 3])
def test_grid_sized_for_the_tree_gives_the_brute_force_answer(dims) -> None:
    rng = np.random.default_rng(dims)
    n = 2000
    pts = rng.uniform(LO, HI, (n, 3))
    if dims == 2:
        pts[:, 2] = 0.7
    frame, shape = grid_for(LO, HI, n, dims)
    assert shape[2] == (1 if dims == 2 else shape[2])
    link = np.empty(n, np.int64)
    head = grid_fill(frame, shape, pts, n, link)
    a_idx, b_idx = np.empty(64, np.int64), np.empty(64, np.int64)
    a_d, b_d = np.empty(64), np.empty(64)
    for x in rng.uniform(LO, HI, (30, 3)):
        if dims == 2:
            x[2] = 0.7
        m = grid_knn(frame, shape, head, link, pts, n, x[0], x[1], x[2], 31, a_idx, a_d)
        assert m == knn_brute(pts, n, x[0], x[1], x[2], 31, b_idx, b_d) == 31
        assert a_idx[:m].tolist() == b_idx[:m].tolist() and a_d[:m].tolist() == b_d[:m].tolist()
