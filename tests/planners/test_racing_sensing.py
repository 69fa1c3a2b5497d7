"""The correctable racing line: a segment's own speed cap in the compiled search, and the caps
of the sensing zones round gates not yet seen."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.planners.racing_problems import two_gates

pytestmark = pytest.mark.unit


def _line(vcap):
    rf, wp, lim, rng = two_gates(vcap=vcap, rounds=6)
    off, vel = np.zeros((4, 2)), np.zeros((4, 3))
    cost = rf.search(wp, lim, off, vel, rng)
    P, V, T, ph, ok = rf.profiles(wp, lim, off, vel)
    assert ok and math.isfinite(cost)
    return rf, wp, lim, P, V, T


def test_a_capped_segment_keeps_below_its_cap_and_the_others_race():
    """The middle segment capped at 1.2 m/s: both its ends and its whole velocity box keep
    below it (the box bounds every instant), the line is slower than the uncapped one."""
    _, _, _, _, V0, T0 = _line([np.inf] * 3)
    rf, wp, lim, P, V, T = _line([np.inf, 1.2, np.inf])
    assert np.linalg.norm(V0[1:3], axis=1).max() > 1.5  # uncapped, the gates are flown faster
    assert np.linalg.norm(V[1:3], axis=1).max() <= 1.2 * 0.999 + 1e-9
    _, _, beta = rf.segment(P[1], V[1], P[2], V[2], False, lim, 1.2)
    assert float(np.linalg.norm(beta)) <= 1.2 + 1e-9
    assert T.sum() > T0.sum()


def test_a_zone_cap_leaves_time_for_the_shift_and_a_wider_bound_slows_more():
    from planners.motion.racing_sensing import correctable_speed, time_to_cover

    reach, wait, shift, brake = 0.6, 0.07, 0.3, 6.4
    cap = correctable_speed(reach, wait, shift, brake, 0.3)
    assert time_to_cover(reach - cap * wait, cap, brake, 0.3) >= shift - 1e-6
    faster = 1.1 * cap
    assert time_to_cover(reach - faster * wait, faster, brake, 0.3) < shift
    assert correctable_speed(reach, wait, 2 * shift, brake, 0.3) < cap


class _Straight:
    """A guide along +x at 1 m/s from the origin, one gate crossed at x = 2 (time 2 s)."""

    gate_times = (2.0,)
    duration = 3.0

    def states(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        p = np.stack([t, np.zeros_like(t), np.ones_like(t)], axis=1)
        return p, np.tile([1.0, 0.0, 0.0], (len(t), 1)), np.zeros((len(t), 3))


def test_a_zone_window_slides_off_a_squeeze_to_the_nearest_roomy_guide_point_earlier_first():
    """Where the guide enters the zone it passes 2 cm from a part (lsy level 2: back through
    gate 3's opening, where gate 4's zone begins): the window goes to the nearest guide
    point before it with the room (the line's clearance and ZONE_ROOM), not beyond
    ZONE_SLIDE_M (a later one only if none is before); without parts it stays at the
    entry."""
    from collision.shapes import BoxPart
    from planners.motion import racing_sensing as rs

    zone = rs.SpeedZone(7, (2.0, 0.0, 1.0), 1.0, 2.5)
    ((section, entry, _),) = rs.zone_entries(_Straight(), (7,), (zone,))
    assert section == 0 and entry[0] == pytest.approx(1.0, abs=0.011)
    box = BoxPart("bar", np.array([1.0, 0.07, 1.0]), np.eye(3), np.array([0.05, 0.05, 0.05]))
    keep = 0.02
    ((_, moved, _),) = rs.zone_entries(_Straight(), (7,), (zone,), [box], keep)
    from planners.motion.clearance import part_distances

    assert float(part_distances(moved[None], [box]).min()) >= keep + rs.ZONE_ROOM - 1e-9
    assert moved[0] < entry[0]  # earlier: the cap starts sooner, never later
    assert entry[0] - moved[0] <= rs.ZONE_SLIDE_M
    wall = BoxPart("wall", np.array([1.0, 0.03, 1.0]), np.eye(3), np.array([2.0, 0.01, 0.01]))
    ((_, stuck, _),) = rs.zone_entries(_Straight(), (7,), (zone,), [wall], keep)
    assert np.allclose(stuck, entry)  # no room within reach: where the guide enters


def test_a_zone_caps_every_segment_from_its_window_on_even_outside_its_radius():
    """The zone's window slid before the radius still starts the cap: its segment and the
    ones after it to the zone's gate are capped, the one before it is not."""
    from planners.motion import racing_fast as rf
    from planners.motion import racing_sensing as rs
    from planners.motion.racing_point_mass import _Waypoint

    wps = [
        _Waypoint(rf.KIND_START, np.array([0.0, 0.0, 1.0]), section=0),
        _Waypoint(rf.KIND_PASS, np.array([0.5, 0.0, 1.0]), section=0),
        _Waypoint(rf.KIND_PASS, np.array([0.9, 0.0, 1.0]), section=0, zone=True),
        _Waypoint(rf.KIND_PASS, np.array([1.5, 0.0, 1.0]), section=0),
        _Waypoint(rf.KIND_GATE, np.array([2.0, 0.0, 1.0]), half=0.1, section=0, gate_id=7),
        _Waypoint(rf.KIND_FREE, np.array([3.0, 0.0, 1.0]), section=1),
    ]
    zone = rs.SpeedZone(7, (2.0, 0.0, 1.0), 1.0, 2.5)
    rs.apply_zones(wps, (zone,))
    assert [w.vcap for w in wps[:-1]] == [math.inf, math.inf, 2.5, 2.5, math.inf]
    assert wps[4].half == zone.half


class _Fast:
    """A guide along +x at `speed` from the origin, one gate crossed at x = `gate_x`."""

    def __init__(self, speed: float, gate_x: float) -> None:
        self.speed = speed
        self.gate_times = (gate_x / speed,)
        self.duration = self.gate_times[0] + 1.0

    def states(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        p = np.stack([self.speed * t, np.zeros_like(t), np.ones_like(t)], axis=1)
        return p, np.tile([self.speed, 0.0, 0.0], (len(t), 1)), np.zeros((len(t), 3))


def test_a_zone_entry_just_ahead_of_a_fast_start_moves_to_where_it_can_brake_to_the_cap():
    """A re-solve from 2.6 m/s, 4 cm before a zone capped at 2 m/s: its window there was
    crossed at rest (the line overshot it and flew back: lsy level 2, 0.85 s of lap). The
    window moves on to where the start can brake to the cap, and is crossed along the
    start's velocity at the cap; a zone the start cannot brake for before its gate starts at
    the start (None); a start already below the cap keeps the guide's entry."""
    from planners.motion import racing_sensing as rs

    brake = 4.0
    zone = rs.SpeedZone(7, (2.0, 0.0, 1.0), 1.96, 2.0)
    ((section, entry, vel),) = rs.zone_entries(_Fast(2.6, 2.0), (7,), (zone,), brake=brake)
    stop = (2.6**2 - 2.0**2) / (2 * brake)
    assert section == 0 and stop <= entry[0] < stop + 0.02
    assert np.allclose(vel, [2.0, 0.0, 0.0])
    short = rs.SpeedZone(7, (0.3, 0.0, 1.0), 0.26, 2.0)
    assert rs.zone_entries(_Fast(2.6, 0.3), (7,), (short,), brake=brake) == [(0, None, None)]
    ((_, slow_entry, slow_vel),) = rs.zone_entries(_Fast(1.5, 2.0), (7,), (zone,), brake=brake)
    assert slow_entry[0] == pytest.approx(0.04, abs=0.011)
    assert np.allclose(slow_vel, [1.5, 0.0, 0.0])
