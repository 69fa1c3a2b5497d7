"""The gate facts of `collision.gates` and `Arena.contains`: one definition each, used by the
world, the legs, the validator and the flight's gate-pass detection alike."""

from __future__ import annotations

import math

import numpy as np
import pytest

from collision.gates import (
    approach_points,
    free_opening,
    gate_frame,
    gate_parts,
    gates_passed,
    opening_bottom,
    passes_in_order,
)
from collision.track import PREDEFINED_GATE_TYPES, Arena, Gate, Margins, Track

TALL = PREDEFINED_GATE_TYPES["tall"]


def _track(order=(1, 2)) -> Track:
    gates = (
        Gate(1, (1.0, 0.0, 1.0), 0.0, "tall", TALL),
        Gate(2, (3.0, 0.0, 1.0), 0.0, "tall", TALL, one_way=True),
    )
    return Track(
        "t", Arena((-1.0, -2.0, 0.0), (5.0, 2.0, 2.0)), (0.0, 0.0, 0.0), gates, order=order
    )


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5, math.pi])
def test_frame_rows_are_u_n_w(yaw):
    f = gate_frame(yaw)
    assert np.allclose(f @ f.T, np.eye(3))
    assert np.allclose(f[1], [math.cos(yaw), math.sin(yaw), 0.0])  # n: direction of flight
    assert np.allclose(np.cross(f[0], f[1]), -f[2])  # u is n turned by +90 degrees about z
    g = Gate(1, (0.0, 0.0, 1.0), yaw, "tall", TALL)
    assert np.array_equal(g.frame, f) and np.array_equal(g.normal, f[1])
    before, after = approach_points(g, 0.5)
    assert np.allclose(after - before, f[1])


def test_opening_and_parts_follow_the_contract():
    g = Gate(1, (0.0, 0.0, 0.6), 0.0, "tall", TALL)
    assert opening_bottom(g) == pytest.approx(0.4)
    assert free_opening(g, Margins(0.1, 0.0, 0.05)) == pytest.approx(0.1)
    parts = gate_parts(g)
    assert [p.name for p in parts][-1] == "gate 1 support"
    assert parts[-1].z_high == pytest.approx(0.35)  # up to the bottom bar's underside
    low = Gate(1, (0.0, 0.0, 0.25), 0.0, "tall", TALL)  # the frame reaches the ground
    assert all("support" not in p.name for p in gate_parts(low))


def test_order_prefix_rule():
    path = np.array([[0.0, 0, 1], [2.0, 0, 1], [4.0, 0, 1]])  # through 1, then 2 along +n
    assert gates_passed(path, _track()) == [1, 2]
    assert gates_passed(path, _track((2, 1))) == [2]  # 1 was crossed before 2: not counted
    assert gates_passed(path[::-1], _track()) == [1]  # 2 is one-way: backwards does not count
    crossings = passes_in_order(path, _track())
    assert [c.point(path)[0] for c in crossings] == [1.0, 3.0]
    # the flight's gate passes by the same rule: tests/experiments/test_gate_passes.py


def test_arena_contains_points_rows_margin_and_nan():
    a = Arena((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    assert a.contains([0.0, 1.0, 0.5]) is True  # the boundary is inside
    assert a.contains([1.1, 0.5, 0.5]) is False and a.contains([1.1, 0.5, 0.5], margin=0.2)
    rows = a.contains(np.array([[0.5, 0.5, 0.5], [np.nan, 0.5, 0.5], [-0.1, 0, 0]]))
    assert rows.tolist() == [True, False, False]
