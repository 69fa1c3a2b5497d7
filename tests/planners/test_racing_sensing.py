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
