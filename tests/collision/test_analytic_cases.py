"""Hand-computed cases, one per bug the seed's tests had, on all three call paths.

A cylinder of radius 1 on the axis x = y = 0 from z = 0 to z = 2 and an axis-aligned box of half
extents (1, 1, 1) centred at (10, 0, 1), in an arena far larger than both, so the answers below
follow from the shapes alone and can be checked by eye.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from collision import World
from collision.fcl_backend import FclWorld
from collision.parts import BoxPart, CylinderPart
from collision.track import Arena

ARENA = Arena((-50.0, -50.0, -50.0), (50.0, 50.0, 50.0))
CYL = CylinderPart("pole", np.array([0.0, 0.0]), 1.0, 0.0, 2.0)
BOX = BoxPart("bar", np.array([10.0, 0.0, 1.0]), np.eye(3), np.array([1.0, 1.0, 1.0]))

# (name, p0, p1, expected, clear): `clear` cases are farther than 1e-5 m from every surface
# or cross it transversally, so FCL is held to the exact answer too
CYLINDER_CASES = [
    ("enters through the top cap, ends inside", (0.2, 0, 3), (0.3, 0, 1.5), True, True),
    ("through both caps", (0.1, 0.1, -1), (0.2, 0, 3), True, True),
    ("wholly inside", (0, 0, 1), (0.5, 0, 1.2), True, True),
    ("vertical, inside the radius, from above", (0.5, 0, 3), (0.5, 0, 1), True, True),
    ("vertical, outside the radius", (1.5, 0, 3), (1.5, 0, -1), False, True),
    ("vertical, stops above the top", (0.5, 0, 3), (0.5, 0, 2.1), False, True),
    ("side wall, straight through", (-2, 0, 1), (2, 0, 1), True, True),
    ("passes above", (-2, 0, 2.5), (2, 0, 2.5), False, True),
    ("tangent to the side wall", (-2, 1, 1), (2, 1, 1), True, False),
    ("just misses the side wall", (-2, 1 + 1e-9, 1), (2, 1 + 1e-9, 1), False, False),
    ("lies in the top cap plane", (-2, 0, 2), (2, 0, 2), True, False),
    ("over the rim: cap in, side out", (0.8, 0, 2.1), (1.2, 0, 1.7), True, True),
    ("zero length inside", (0.3, 0.3, 1), (0.3, 0.3, 1), True, True),
    ("zero length outside", (1.3, 0.3, 1), (1.3, 0.3, 1), False, True),
    ("zero length on the top cap", (0.3, 0.3, 2), (0.3, 0.3, 2), True, False),
]
BOX_CASES = [
    ("straight through two faces", (8, 0.5, 0.5), (12, 0.5, 0.5), True, True),
    ("parallel to a face, outside", (8, 1.5, 0.5), (12, 1.5, 0.5), False, True),
    ("parallel to two faces, through", (10.2, 0.3, -1), (10.2, 0.3, 3), True, True),
    ("lies in a face plane, across the face", (8, 1, 0.5), (12, 1, 0.5), True, False),
    ("lies in a face plane, within the face", (10.2, 1, 0.2), (10.5, 1, 0.3), True, False),
    ("in a face plane, beside the face", (11.5, 1, 0), (13, 1, 0), False, True),
    ("along an edge", (8, 1, 2), (12, 1, 2), True, False),
    ("through a corner only", (12, 2, 3), (10, 0, 1), True, True),
    ("touching a corner", (12, 2, 3), (11, 1, 2), True, False),
    ("wholly inside", (9.5, 0.2, 0.5), (10.5, -0.2, 1.5), True, True),
    ("one endpoint inside", (10.5, 0, 1), (20, 5, 5), True, True),
    ("zero length inside", (10.5, 0.5, 0.5), (10.5, 0.5, 0.5), True, True),
    ("zero length outside", (11.5, 0.5, 0.5), (11.5, 0.5, 0.5), False, True),
    ("zero length on a face", (11, 0.5, 0.5), (11, 0.5, 0.5), True, False),
]
CASES = CYLINDER_CASES + BOX_CASES


@pytest.fixture(scope="module")
def worlds() -> tuple[World, FclWorld]:
    return World.from_parts([CYL, BOX], ARENA), FclWorld.from_parts([CYL, BOX], ARENA)


@pytest.mark.parametrize("name, p0, p1, expected, clear", CASES, ids=[c[0] for c in CASES])
def test_hand_computed(worlds, name, p0, p1, expected, clear) -> None:
    world, fw = worlds
    a, b = np.array([p0], float), np.array([p1], float)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no division by zero, no invalid values escape
        assert bool(world.segments_collide(a, b)[0]) is expected, "batch"
        assert world.segment_collides(p0, p1) is expected, "scalar"
        # the reverse direction is the same segment
        assert bool(world.segments_collide(b, a)[0]) is expected, "batch reversed"
        assert world.segment_collides(p1, p0) is expected, "scalar reversed"
    if clear:
        assert fw.segment_collides(p0, p1) is expected, "FCL"
    if p0 == p1:
        assert world.point_collides(p0) is expected
        assert bool(world.points_collide(a)[0]) is expected


def test_the_arena_is_part_of_the_world(worlds) -> None:
    world, fw = worlds
    inside, outside = (0.0, 20.0, 0.0), (0.0, 60.0, 0.0)
    for w in (world, fw):
        assert not w.segment_collides(inside, (1.0, 20.0, 0.0))
        assert w.segment_collides(inside, outside)
        assert w.point_collides(outside) and not w.point_collides(inside)


def test_fcl_refuses_a_cylinder_without_volume() -> None:
    flat = CylinderPart("disc", np.array([0.0, 0.0]), 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="disc"):
        FclWorld.from_parts([flat], ARENA)


def test_fcl_handles_a_flat_box_without_hanging() -> None:
    plate = BoxPart("plate", np.array([0.0, 0.0, 1.0]), np.eye(3), np.array([1.0, 1.0, 0.0]))
    world, fw = World.from_parts([plate], ARENA), FclWorld.from_parts([plate], ARENA)
    for p0, p1 in [((-2, 0, 1), (2, 0, 1)), ((-2, 0, 1.5), (2, 0, 1.5)), ((0, 0, 0), (0, 0, 2))]:
        assert fw.segment_collides(p0, p1) == world.segment_collides(p0, p1)


def test_nan_coordinates_collide_on_every_path(worlds) -> None:
    world, fw = worlds
    bad, good = np.array([[np.nan, 0.0, 1.0]]), np.array([[0.0, 30.0, 1.0]])
    assert world.segments_collide(bad, good)[0] and world.segment_collides(bad[0], good[0])
    assert fw.segments_collide(bad, good)[0]
    assert not world.segments_hit_parts(bad, good).any()
