"""The racing line's repairs: a window added where the shaped line cuts a part goes into the
line in the plan's order, whatever window is already there."""

from __future__ import annotations

import numpy as np
import pytest

from planners.motion import racing_checks as rck
from planners.motion import racing_fast as rf
from planners.motion import racing_line as rl
from planners.motion import racing_point_mass as rpm
from planners.motion import racing_windows as rwin

pytestmark = pytest.mark.unit


def _at(guide, share: float):
    """The guide's time, point and velocity `share` of the way through its first section."""
    t = share * float(guide.gate_times[0])
    p, v, _ = guide.states(np.array([t]))
    return t, p[0], v[0]


def test_a_repair_beyond_a_window_goes_in_after_it(level2):
    """A cut in the segment before a window whose mend lies past that window on the guide (the
    guide points near the window are not taken): inserted right after the cut segment's start,
    the line would fly out past the window and back (lsy level 2, gate 1's sighting: 6.3 s
    laps, the repairs ran out); it goes in after the window."""
    plan, world, guide = level2
    o = rl.RacingOptions()
    wps = rpm._waypoints(plan, world, guide, guide.v_max, guide.a_max, o)
    keep = o.line_margin + rpm.shaping_shift(guide.a_max, o) + rck.CHECK_GROW
    t1, p1, v1 = _at(guide, 0.35)
    rwin._place(wps, 0, p1, v1, world, keep, rwin.CORNER_WINDOW).guide_t = t1
    assert [w.kind for w in wps[:3]] == [rf.KIND_START, rf.KIND_PASS, rf.KIND_GATE]
    line = rpm.solve_point_mass(wps, guide.v_max, guide.a_max, rl.RacingOptions(grid_rounds=2))
    _, target, _ = _at(guide, 0.75)
    assert np.linalg.norm(target - p1) > rwin.MIN_WAYPOINT_GAP  # not narrowing the window
    tm = 0.5 * float(line.times[1])  # in the first segment: start -> the window
    assert rwin._insert(wps, line, tm, 0, target, guide, world, keep)
    passes = [w for w in wps if w.section == 0 and w.kind == rf.KIND_PASS]
    assert len(passes) == 2 and passes[0].guide_t == t1
    t = np.linspace(0.0, float(guide.gate_times[0]), 300)
    pts = guide.states(t)[0]
    times = [t[int(np.argmin(np.linalg.norm(pts - w.pos, axis=1)))] for w in passes]
    assert times == sorted(times)  # in the plan's order
    assert wps[1].check and wps[2].check  # the segment into the new window is kept clear
