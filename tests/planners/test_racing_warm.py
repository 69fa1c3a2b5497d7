"""A re-solve in flight seeded from the line being flown (`planners.motion.racing_warm`)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from collision.gates import gates_passed
from collision.world import World
from experiments.tracks import load_track
from experiments.trials import true_track
from planners.motion.racing_checks import dense_times
from planners.motion.racing_ground import lsy_plan
from planners.motion.racing_warm import FlownLine, flown_crossings, flown_line, nearest_in_order
from planners.motion.settings import TrajectorySettings
from planners.motion.trajectory import build_trajectory
from planners.problem import Budget
from planners.race import plan_race
from planners.replan import InFlight, replan_rest
from planners.settings import PlanSettings

LINE = TrajectorySettings(method="time-optimal")
PLAN = PlanSettings(iterations=300)


def test_a_route_through_one_place_twice_matches_each_pass_to_its_own_waypoint():
    """lsy level 2 flies back through gate 3's opening: the nearest sample alone would give
    both of its waypoints the same pass."""
    out = np.linspace(0.0, 1.0, 11)
    samples = np.array([[x, 0.0, 0.0] for x in out] + [[x, 0.1, 0.0] for x in out[::-1]])
    points = np.array([[0.5, 0.05, 0.0], [0.9, 0.0, 0.0], [0.5, 0.05, 0.0]])
    idx, dist = nearest_in_order(points, samples)
    assert list(idx) == [5, 9, 16]  # out at x 0.5, on to 0.9, back at x 0.5
    assert np.allclose(dist, [0.05, 0.0, 0.05])


def _window(kind, pos, half, cross=1.0, depth=0.0):
    from planners.motion.racing_point_mass import _Waypoint

    frame = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])  # u, normal, w
    return _Waypoint(kind, np.asarray(pos, float), frame, half, cross, depth=depth)


def test_the_flown_line_keeps_the_windows_it_still_crosses_and_no_others():
    from planners.motion import racing_fast as rf

    t = np.arange(0.0, 1.0, 0.01)
    pos = np.stack([np.full_like(t, 0.05), 2.0 * t - 0.5, np.zeros_like(t)], axis=1)
    vel = np.tile([0.0, 2.0, 0.0], (len(t), 1))
    flown = FlownLine(t, pos, vel, 1.0)
    wps = [
        _window(rf.KIND_START, pos[0], 0.0),
        _window(rf.KIND_GATE, [0.0, 0.0, 0.0], 0.1, depth=0.02),  # crossed 5 cm off centre
        _window(rf.KIND_PASS, [0.2, 0.5, 0.0], 0.1),  # a window it misses by 5 cm
        _window(rf.KIND_GATE, [0.0, 1.0, 0.0], 0.1, cross=-1.0),  # crossed the wrong way
        _window(rf.KIND_END, pos[-1], 0.0),
    ]
    kept = flown_crossings(wps, flown, v_max=4.0, vmin=0.3)
    assert kept == [False, True, False, False, False]
    assert wps[1].offset == pytest.approx((0.05, 0.0)) and np.allclose(wps[1].solved, [0, 2, 0])
    assert wps[2].solved is None and wps[3].solved is None


@pytest.fixture(scope="module")
def racing():
    track = load_track("lsy-level2")
    nominal = track.nominal()
    world = World.from_track(nominal)
    plan = plan_race(nominal, "biased-rrtstar", {}, seed=0, budget=Budget(iterations=300))
    flown = lsy_plan(plan, world)
    line = build_trajectory(flown, world, LINE)
    spline = build_trajectory(flown, world)
    known = true_track(track, 0, 0)
    world = World.from_track(known.nominal())
    replanned = replan_rest(known, world, PLAN, LINE, line, 2.2, 2, 0).trajectory  # gates 3, 4
    return known, world, line, spline, replanned


def test_only_a_line_made_in_flight_seeds_a_re_solve(racing):
    _, _, line, spline, replanned = racing
    assert line.method == "time-optimal", (line.info or {}).get("fallback")
    assert replanned.method == "time-optimal"
    assert flown_line(spline, 1.5) is None
    assert flown_line(line, 1.5) is None  # the race's first line: the nominal gates
    seed = flown_line(replanned, 0.2)
    assert seed is not None and seed.t[0] == 0.0
    assert np.allclose(seed.pos[0], replanned.states(0.2)[0][0])
    assert seed.lap == pytest.approx(replanned.gate_times[-1] - 0.2)


def test_a_re_solve_kept_on_the_flown_line_is_a_verified_line_from_the_state_in_flight(racing):
    known, world, _, _, flown = racing
    t = 0.2
    next_gate = 2 + int(np.sum(np.asarray(flown.gate_times) <= t))
    res = replan_rest(known, world, PLAN, LINE, flown, t, next_gate, 1,
                      flight=InFlight(seed=True))  # fmt: skip
    new = res.trajectory
    assert new is not None and new.method == "time-optimal", res.line_fallback
    (p0,), _, _ = new.states(0.0)
    assert np.linalg.norm(p0 - flown.states(t)[0][0]) < 0.015
    pts = new.states(dense_times(new.curve.poly, 4.0))[0]
    assert not world.segments_collide(pts[:-1], pts[1:]).any()
    rest = known.order[next_gate:]
    assert gates_passed(pts, replace(known, order=tuple(rest))) == list(rest)


def test_a_lines_nearest_approach_is_min_clearance_compiled(racing):
    """The line's record takes its clearance from `nearest_approach` (the re-solve's dense
    samples against every part without the (N, P) matrix): the same as `min_clearance`."""
    from planners.motion.clearance import min_clearance, nearest_approach

    _, world, line, _, _ = racing
    pts = line.states(np.linspace(0.0, line.duration, 700))[0]
    pts = np.vstack([pts, [[0.0, 0.0, 0.0]], world.parts[0].center])  # on the ground, inside
    d, name, i = nearest_approach(pts, world.parts)
    d0, name0, i0 = min_clearance(pts, world.parts)
    assert d == pytest.approx(d0, abs=1e-12) and d < 0 and (name, i) == (name0, i0)
    d, name, i = nearest_approach(pts[:700], world.parts)
    d0, name0, i0 = min_clearance(pts[:700], world.parts)
    assert d == pytest.approx(d0, abs=1e-12) and (name, i) == (name0, i0)
    assert nearest_approach(pts, [])[0] == float("inf")
