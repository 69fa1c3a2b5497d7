"""The small-batch path (a planner's few dozen segments per call) gives the large path's answers.

`World.segments_collide` / `segments_hit_parts` take a separate route for up to `_SMALL`
segments: one box cull against every part, then per-pair float tests for a few pairs or the
vectorised exact tests for more. Every route must agree bit for bit with the large-batch path
(grid and slab culls, then the vectorised tests) on the equivalence suite's hard families and
random segments, in batches of every size from 1 to `_SMALL`, including NaN and outside rows.
"""

from __future__ import annotations

import numpy as np
import pytest

import collision.world as cw
from collision import World
from experiments.tracks import default_track_path, load_track, shipped_tracks
from tests.collision.cases import hard_families, random_segments


def _cases(path: str) -> tuple[World, np.ndarray, np.ndarray]:
    world = World.from_track(load_track(path))
    rng = np.random.default_rng(7)
    fams = {"random": random_segments(world, 4000, rng), **hard_families(world, rng)}
    p0 = np.concatenate([a for a, _ in fams.values()])
    p1 = np.concatenate([b for _, b in fams.values()])
    keep = rng.permutation(len(p0))[:6000]  # shuffled, so batches mix families and parts
    p0, p1 = p0[keep], p1[keep]
    p0[::397] = np.nan  # NaN rows count as outside on every path
    return world, p0, p1


def _batches(n: int, rng: np.random.Generator):
    i = 0
    while i < n:
        m = int(rng.integers(1, cw._SMALL + 1))
        yield slice(i, min(n, i + m))
        i += m


@pytest.mark.parametrize("route", ["few pairs: float tests", "many pairs: vectorised tests"])
@pytest.mark.parametrize("path", list(dict.fromkeys([default_track_path(), *shipped_tracks()])))
def test_small_batches_match_the_large_path(path, route, monkeypatch) -> None:
    world, p0, p1 = _cases(path)
    large_collide = world.segments_collide(p0, p1)  # > _SMALL rows: the grid path
    large_parts = world.segments_hit_parts(p0, p1)
    assert len(p0) > cw._SMALL and large_collide.any() and not large_collide.all()
    monkeypatch.setattr(cw, "_FEW_PAIRS", 10**9 if route.startswith("few") else -1)
    rng = np.random.default_rng(11)
    for s in _batches(len(p0), rng):
        assert np.array_equal(world.segments_collide(p0[s], p1[s]), large_collide[s]), s
        assert np.array_equal(world.segments_hit_parts(p0[s], p1[s]), large_parts[s]), s
    # many segments to one endpoint, passed as a broadcast view (as the planner does)
    for i in range(0, 600, 40):
        sl = slice(i, i + 1 + i % cw._SMALL)
        end = np.broadcast_to(p1[i], p0[sl].shape)
        got = world.segments_collide(p0[sl], end)
        with monkeypatch.context() as m:
            m.setattr(cw, "_SMALL", 0)  # every size takes the large path
            assert np.array_equal(got, world.segments_collide(p0[sl], end))


def test_small_batch_edge_shapes() -> None:
    world = World.from_track(load_track(default_track_path()))
    empty = np.zeros((0, 3))
    assert world.segments_collide(empty, empty).shape == (0,)
    assert world.segments_hit_parts(empty, empty).shape == (0, len(world.parts))
    inside = (world.arena_low + world.arena_high) / 2 + [0.0, 0.0, 0.4]
    outside = world.arena_high + 1.0
    got = world.segments_collide([inside, outside, inside], [inside, inside, outside])
    assert got.tolist() == [world.segment_collides(inside, inside), True, True]
