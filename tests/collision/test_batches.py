"""Every way of asking the World gives the kernel's one answer, and counts checks as before.

There is one exact implementation (`collision.kernel`); what can still go wrong is the Python
around it: shapes, layouts (broadcast views, lists, integers), NaN rows and the
`segment_checks` count. Batches of every size from 1 to 64 (a planner's candidate parents and
rewires) must equal one large batch and one call per segment, on the equivalence suite's hard
families and random segments.
"""

from __future__ import annotations

import numpy as np
import pytest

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
        m = int(rng.integers(1, 65))
        yield slice(i, min(n, i + m))
        i += m


@pytest.mark.parametrize("path", list(dict.fromkeys([default_track_path(), *shipped_tracks()])))
def test_batches_of_every_size_and_layout_agree(path) -> None:
    world, p0, p1 = _cases(path)
    large = world.segments_collide(p0, p1)
    large_parts = world.segments_hit_parts(p0, p1)
    assert large.any() and not large.all() and large_parts.any()
    assert large[::397].all() and not large_parts[::397].any()  # NaN: outside, meets no part
    one = np.array(
        [world.segment_collides(a, b) for a, b in zip(p0.tolist(), p1.tolist(), strict=True)]
    )
    assert np.array_equal(one, large)
    assert np.array_equal(large_parts.any(axis=1) & ~large, np.zeros(len(p0), bool))
    rng = np.random.default_rng(11)
    for s in _batches(len(p0), rng):
        assert np.array_equal(world.segments_collide(p0[s], p1[s]), large[s]), s
        assert np.array_equal(world.segments_hit_parts(p0[s], p1[s]), large_parts[s]), s
    # many segments to one endpoint, passed as a broadcast view (as the planner does), and
    # the reversed, Fortran-ordered and list forms of the same segments
    for i in range(0, 600, 40):
        sl = slice(i, i + 1 + i % 64)
        end = np.broadcast_to(p1[i], p0[sl].shape)
        got = world.segments_collide(p0[sl], end)
        assert np.array_equal(got, [world.segment_collides(a, p1[i]) for a in p0[sl]])
        assert np.array_equal(got, world.segments_collide(np.asfortranarray(end), p0[sl]))
        assert np.array_equal(got, world.segments_collide(p0[sl].tolist(), end.tolist()))


def test_edge_shapes_and_check_counts() -> None:
    world = World.from_track(load_track(default_track_path()))
    empty = np.zeros((0, 3))
    assert world.segments_collide(empty, empty).shape == (0,)
    assert world.segments_hit_parts(empty, empty).shape == (0, len(world.parts))
    assert world.points_collide(empty).shape == (0,)
    inside = (world.arena_low + world.arena_high) / 2 + [0.0, 0.0, 0.4]
    outside = world.arena_high + 1.0
    world.segment_checks = 0
    got = world.segments_collide([inside, outside, inside], [inside, inside, outside])
    assert got.tolist() == [world.segment_collides(inside, inside), True, True]
    assert world.segment_collides([0, 0, 0], [1, 1, 1]) == world.segment_collides(
        (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)
    )  # integers are coordinates too
    world.point_collides(inside)
    world.points_collide([inside, outside])
    world.segments_hit_parts([inside], [outside])
    # a batch counts its segments, a single segment or point one; parts and point batches none
    assert world.segment_checks == 3 + 1 + 2 + 1
