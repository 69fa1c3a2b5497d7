"""The in-flight racing line through an opening its route passes back through (lsy level 2:
out through gate 3, back through it to gate 4): windows at the frame's faces, and the
turn beyond it."""

from __future__ import annotations

import numpy as np
import pytest

from planners.motion import racing_checks as rck
from planners.motion import racing_fast as rf
from planners.motion import racing_line as rl
from planners.motion import racing_point_mass as rpm
from planners.motion import racing_windows as rwin

pytestmark = pytest.mark.unit


def test_the_route_back_through_gate_3_gets_windows_at_its_faces_and_a_turn_beyond(level2):
    plan, world, guide = level2
    o = rl.RacingOptions(openings=True)
    wps = rpm._waypoints(plan, world, guide, guide.v_max, guide.a_max, o)
    keep = o.line_margin + rpm.shaping_shift(guide.a_max, o) + rck.CHECK_GROW
    rwin._through_openings(
        wps, guide, rck.guide_sections(guide), plan.track, world, o, guide.a_max, keep
    )
    gate = plan.track.gate(3)
    frame, centre = np.asarray(gate.frame), np.asarray(gate.center)
    section = list(plan.track.order).index(4)  # gate 3 -> gate 4
    faces = [w for w in wps if w.opening]
    assert len(faces) == 2 and all(w.section == section for w in faces)
    along = [float((w.pos - centre) @ frame[1]) for w in faces]
    assert along[0] > 0 > along[1]  # from behind the gate (its exit side) back to its front
    assert all(np.dot(w.frame[1], frame[1]) < -0.99 for w in faces)  # crossed backwards
    assert all(w.half > 0 and w.check for w in faces)
    run = [w for w in wps if w.section == section and w.kind == rf.KIND_PASS]
    first = next(k for k, w in enumerate(run) if w is faces[0])
    assert run[first - 1].check  # the segment into the frame is kept clear
    # before the faces, the turn: past the frame, where the plan's spline turns back
    turn = run[:first]
    assert turn and max(float((w.pos - centre) @ frame[1]) for w in turn) > along[0]
    # nothing else of the section left inside the frame
    rest = [w for w in run if not w.opening]
    assert all(abs(float((w.pos - centre) @ frame[1])) > along[0] for w in rest)


def test_without_the_option_no_opening_windows(level2):
    plan, world, guide = level2
    o = rl.RacingOptions()
    wps = rpm._waypoints(plan, world, guide, guide.v_max, guide.a_max, o)
    assert not o.openings and rl.IN_FLIGHT["openings"]
    assert not any(w.opening for w in wps)
