"""The compiled racing line: around a pole the straight line hits, limits at every instant, gates
in order through the shrunk opening, a true lower bound below it and below the NLP, clear
failures naming the gate, reproducible, a reported fallback, one flight."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from collision.fcl_backend import FclWorld
from collision.gates import gates_passed
from collision.track import PREDEFINED_GATE_TYPES, Arena, Gate, Margins, Obstacle, Track
from collision.world import World
from planners.errors import FlightError
from planners.motion.racing_line import racing_trajectory
from planners.motion.racing_point_mass import GRAVITY
from planners.motion.racing_types import RacingOptions, UnflyableGate
from planners.motion.settings import TrajectorySettings
from planners.motion.trajectory import build_trajectory
from planners.problem import Budget
from planners.race import plan_race

V_MAX, A_MAX = 3.0, 6.0
THRUST = 18.0  # m/s^2 of collective thrust per mass: binds when the line climbs hard
TILT = np.radians(50)
OPTIONS = RacingOptions(node_spacing=0.2, thrust_accel_max=THRUST, max_tilt=TILT)
TALL = PREDEFINED_GATE_TYPES["tall"]


def pole_track(margins: Margins = Margins()) -> Track:  # noqa: B008
    """Two gates facing +x, one way, 2 m apart, a pole on the line between their centres."""
    return Track(
        name="pole-between",
        arena=Arena((-2.5, -1.5, 0.0), (2.5, 1.5, 2.0)),
        start_pos=(-2.0, -0.6, 0.03),
        gates=(
            Gate(1, (-1.0, 0.0, 1.0), 0.0, "tall", TALL, one_way=True),
            Gate(2, (1.0, 0.0, 1.0), 0.0, "tall", TALL, one_way=True),
        ),
        obstacles=(Obstacle((0.0, 0.0), 0.05, 1.5),),
        margins=margins,
    )


@pytest.fixture(scope="module")
def setup():
    track = pole_track()
    world = World.from_track(track)
    plan = plan_race(track, "biased-rrtstar", seed=1, budget=Budget(iterations=400), world=world)
    assert plan.solved, plan.failure
    return track, world, plan


@pytest.fixture(scope="module")
def spline(setup):
    _, world, plan = setup
    return build_trajectory(plan, world, TrajectorySettings(v_max=V_MAX, a_max=A_MAX))


@pytest.fixture(scope="module")
def line(setup, spline):
    track, world, plan = setup
    return racing_trajectory(plan, world, V_MAX, A_MAX, options=OPTIONS, spline=spline)


def dense(traj):
    x = traj.curve.poly.x
    steps = [np.linspace(a, b, 12, endpoint=False) for a, b in zip(x[:-1], x[1:], strict=True)]
    t = np.concatenate(steps + [x[-1:]])
    return t, traj.curve.poly(t)


def test_avoids_the_pole_the_straight_line_hits(setup, line):
    track, world, _ = setup
    g1, g2 = (np.asarray(track.gate(i).center) for i in (1, 2))
    assert world.segments_collide(g1[None], g2[None])[0]  # the straight line hits the pole
    traj, info = line
    assert info.status == "solved" and info.solver == "compiled point mass"
    _, pts = dense(traj)
    fcl_world = FclWorld.from_track(track)
    assert not fcl_world.segments_collide(pts[:-1], pts[1:]).any()
    assert traj.min_clearance_m >= 0
    # the plan's side of the pole: the line and the plan's spline do not wind round it
    from planners.motion.racing_checks import _winding

    sp = build_trajectory(setup[2], world, TrajectorySettings(v_max=V_MAX, a_max=A_MAX))
    sp_pts = sp.states(np.linspace(0, sp.duration, 500))[0]
    loop = np.concatenate([pts, sp_pts[::-1]])
    assert abs(_winding(loop, np.zeros(2))) < 0.5


def test_limits_hold_at_every_instant(line):
    traj, info = line
    t, _ = dense(traj)
    _, vel, acc = traj.states(t)
    tol = 1 + 1e-6
    assert np.linalg.norm(vel, axis=1).max() <= V_MAX * tol
    assert np.linalg.norm(acc, axis=1).max() <= A_MAX * tol
    thrust = acc + np.array([0.0, 0.0, GRAVITY])
    assert np.linalg.norm(thrust, axis=1).max() <= THRUST * tol
    lean = np.arctan2(np.linalg.norm(thrust[:, :2], axis=1), thrust[:, 2])
    assert lean.max() <= TILT * tol
    # the jerk is constant on each interval: its value at every interval's midpoint is all of it
    x = traj.curve.poly.x
    jerk = traj.curve.poly(0.5 * (x[:-1] + x[1:]), 3)
    assert np.linalg.norm(jerk, axis=1).max() <= info.jerk_max * tol
    # continuous acceleration: both sides of every break agree
    left, right = traj.curve.poly(x[1:-1] - 1e-9, 2), traj.curve.poly(x[1:-1] + 1e-9, 2)
    assert np.abs(left - right).max() < 1e-4
    # starts from the takeoff hover and ends at rest
    assert np.allclose(vel[[0, -1]], 0, atol=1e-6) and np.allclose(acc[[0, -1]], 0, atol=1e-4)


def test_gates_in_order_through_the_shrunk_opening_along_n(setup, line):
    track, _, _ = setup
    traj, _ = line
    _, pts = dense(traj)
    g = track.margins.gate_inflation
    shrunk = replace(track.gates[0].kind, opening=track.gates[0].kind.opening - 2 * g)
    narrow = replace(track, gates=tuple(replace(gate, kind=shrunk) for gate in track.gates))
    assert gates_passed(pts, narrow) == list(track.order)  # one-way: along +n only
    # against +n the same gates are not passed
    assert gates_passed(pts[::-1], narrow) == []
    assert len(traj.gate_times) == 2 and 0 < traj.gate_times[0] < traj.gate_times[1]


def test_faster_than_the_spline_and_the_bound_below_every_lap(setup, spline, line):
    """The bound (the exact point-mass limits, full openings, a relaxation) is below the
    compiled line, the NLP's line (--refine) and the NLP's point-mass reference."""
    from planners.motion.racing_refine import lap_bound

    track, world, plan = setup
    traj, info = line
    assert traj.lap_duration < spline.lap_duration
    assert traj.method == "time-optimal" and traj.info["iterations"] == info.iterations
    bound = lap_bound(plan, world, V_MAX, A_MAX, spline=spline, node_spacing=0.2)
    refined, rinfo = racing_trajectory(
        plan, world, V_MAX, A_MAX, options=OPTIONS, spline=spline, refine=True, point_mass=True
    )
    assert rinfo.solver == "casadi/ipopt" and rinfo.initial_guess == "compiled line"
    assert 0 < bound.lap <= info.point_mass_lap_s <= info.lap_s
    assert bound.lap <= refined.lap_duration and bound.lap <= rinfo.point_mass_lap_s


def test_same_inputs_same_line(setup, spline, line):
    track, world, plan = setup
    again, _ = racing_trajectory(plan, world, V_MAX, A_MAX, options=OPTIONS, spline=spline)
    a, b = line[0].curve.poly, again.curve.poly
    assert np.array_equal(a.x, b.x) and np.array_equal(a.c, b.c)


def test_an_opening_the_inflation_closes_is_refused(setup, spline):
    _, world, plan = setup
    closed = replace(plan, track=pole_track(Margins(safety=0.1, gate_uncertainty=0.12)))
    with pytest.raises(UnflyableGate, match="gate 1's opening 0.4 m shrunk by the inflation") as e:
        racing_trajectory(closed, world, V_MAX, A_MAX, options=OPTIONS, spline=spline)
    assert isinstance(e.value, FlightError) and len(e.value.lines) == 1  # exit 4
    # never a fallback: build_trajectory lets it through
    with pytest.raises(UnflyableGate):
        build_trajectory(
            closed, world, TrajectorySettings(v_max=V_MAX, a_max=A_MAX, method="time-optimal")
        )


def test_limits_no_line_can_meet_name_the_gate(setup, spline):
    _, world, plan = setup
    with pytest.raises(UnflyableGate, match="cannot hold the drone up"):
        racing_trajectory(
            plan, world, V_MAX, A_MAX, spline=spline, options=replace(OPTIONS, thrust_accel_max=9.0)
        )
    with pytest.raises(UnflyableGate, match="gate 1 must be crossed at 3 m/s"):
        racing_trajectory(
            plan, world, V_MAX, A_MAX, spline=spline, options=replace(OPTIONS, min_gate_speed=3.0)
        )


def test_the_fallback_to_the_spline_is_reported(setup):
    """No window repair allowed and nothing to splice: the spline flies and says why."""
    _, world, plan = setup
    stuck = replace(OPTIONS, repairs=0, grid_rounds=1)
    traj = build_trajectory(
        plan,
        world,
        TrajectorySettings(v_max=V_MAX, a_max=A_MAX, method="time-optimal"),
        racing=stuck,
    )
    if traj.method == "spline":
        assert traj.info["requested"] == "time-optimal" and traj.info["fallback"]
        assert traj.info["fallback_reason"] == traj.info["fallback"]
    else:  # the spliced path was free: the line flies, verified
        assert traj.info["fallback"] == "" and traj.min_clearance_m >= 0


def test_refine_starts_from_the_spline_when_the_compiled_line_fails(setup, spline, monkeypatch):
    """--refine does not depend on the compiled line: where that line cannot be made (on the
    shipped tracks since their poles grow by their bounds' cover), the NLP starts from the
    plan's spline, as it did before the compiled line, and says so."""
    import planners.motion.racing_line as rl
    from planners.errors import PlanningError

    _, world, plan = setup

    def fails(*args, **kwargs):
        raise PlanningError("racing line: the line cuts a part (test)")

    monkeypatch.setattr(rl, "fast_line", fails)
    with pytest.raises(PlanningError, match="cuts a part"):
        racing_trajectory(plan, world, V_MAX, A_MAX, options=OPTIONS, spline=spline)
    refined, info = racing_trajectory(
        plan, world, V_MAX, A_MAX, options=OPTIONS, spline=spline, refine=True
    )
    assert refined.method == "time-optimal" and info.initial_guess == "spline"
    assert refined.lap_duration < spline.lap_duration


def test_repair_windows_merge_and_hold_the_changed_waypoints_inside():
    from planners.motion.racing_point_mass import windows

    assert windows([5], 20, 3) == [(2, 8)]
    assert windows([1, 18], 20, 3) == [(0, 4), (15, 19)]
    assert windows([5, 9], 20, 3) == [(2, 12)]  # overlapping ranges become one


def test_a_local_re_solve_keeps_the_chain_outside_its_window():
    from planners.motion import racing_fast as rf
    from planners.motion.racing_point_mass import _Waypoint, solve_point_mass, solve_windows

    frame = np.eye(3)[[1, 0, 2]]  # crossing along +x
    wps = [_Waypoint(rf.KIND_START, np.zeros(3))]
    for k in range(1, 7):
        wps.append(_Waypoint(rf.KIND_GATE, np.array([1.5 * k, 0.3 * (k % 2), 1.0]), frame,
                             0.1, depth=0.05))  # fmt: skip
    wps.append(_Waypoint(rf.KIND_END, np.array([11.0, 0.0, 1.0])))
    o = RacingOptions(grid_rounds=6)
    full = solve_point_mass(wps, 4.0, 8.0, o)
    before = [w.solved.copy() for w in wps]
    wps[6].half *= 0.5  # a repair narrows one window
    wps[6].dirty = True
    local = solve_windows(wps, [6], 4.0, 8.0, o, reach=2)
    for k in range(0, 5):  # outside [4, 8], and its fixed end 4: as solved
        np.testing.assert_array_equal(wps[k].solved, before[k])
    np.testing.assert_allclose(local.T[:4], full.T[:4])
    assert np.all(np.isfinite(local.T)) and not any(w.dirty for w in wps)
    assert abs(local.lap - full.lap) < 0.5  # the rest of the chain re-joins it


def test_a_start_at_rest_loses_less_than_half_the_filter(setup, spline):
    """The box filter delays a start from rest by tau / 2 (its ramp from rest is twice as long
    as the jerk limit needs); the virtual past before the start wins back part of it, the
    filtered start still at rest, within every limit (`test_limits_hold_at_every_instant`)."""
    from planners.motion.racing_line import fast_line

    track, world, plan = setup
    fast = fast_line(plan, world, V_MAX, A_MAX, OPTIONS, spline)
    lead = fast.point_mass.gate_times()[0] + 0.5 * fast.tau - fast.traj.gate_times[0]
    assert 0.1 * fast.tau <= lead < 0.5 * fast.tau
    p, v, a = fast.traj.states(np.array([0.0]))
    assert np.allclose(p[0], fast.point_mass.P[0], atol=1e-9)
    assert np.allclose(v, 0, atol=1e-9) and np.allclose(a, 0, atol=1e-6)


def test_an_added_waypoint_the_line_stops_at_is_dropped_where_it_is_faster():
    """A window pinning a U-turn's apex where both axes turn back (as the plan's approach point
    round a gate's frame does) is a full stop for the search; the line without it is checked
    (no cut, gates in order) and kept because it is faster."""
    from types import SimpleNamespace

    from collision.gates import free_opening
    from planners.motion import racing_checks as rck
    from planners.motion import racing_fast as rf
    from planners.motion import racing_point_mass as rpm
    from planners.motion import racing_polish as rpol

    track = Track(
        name="u-turn",
        arena=Arena((-2.5, -1.5, 0.0), (2.5, 2.5, 2.0)),
        start_pos=(-1.5, 0.0, 1.0),
        gates=(
            Gate(1, (0.0, 0.0, 1.0), 0.0, "tall", TALL, one_way=True),
            Gate(2, (0.0, 1.0, 1.0), np.pi, "tall", TALL, one_way=True),
        ),
        obstacles=(),
    )
    world = World.from_track(track)
    o, v, a = RacingOptions(), V_MAX, A_MAX
    tau = rpm.filter_window(a, o)
    corners = [np.array(p, float) for p in ([-1.5, 0, 1], [0, 0, 1], [0.8, 1.4, 1], [0, 1, 1])]
    corners.append(np.array([-1.5, 1.0, 1.0]))
    wps = [rpm._Waypoint(rf.KIND_START, corners[0])]
    for k, gid in enumerate((1, 2)):
        g = track.gate(gid)
        frame, c = np.asarray(g.frame, float), np.asarray(g.center, float)
        half = free_opening(g, track.margins) / 2 - o.line_margin - rpm.shaping_shift(a, o)
        depth = rpm._frame_depth(world, gid, c, frame[1]) + o.line_margin
        wps.append(rpm._Waypoint(rf.KIND_GATE, c, frame, half - rpm.WINDOW_SLACK, depth=depth,
                                vel=2 * frame[1], section=k, gate_id=gid))  # fmt: skip
        if k == 0:  # the apex, pinned beyond both gates
            frame = np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]])
            wps.append(rpm._Waypoint(rf.KIND_PASS, corners[2], frame, 0.02, vel=frame[1],
                                    section=1, check=True))  # fmt: skip
    wps.append(rpm._Waypoint(rf.KIND_END, corners[4], section=2))
    geo = rck._grown_geometry(world, o.line_margin + rpm.shaping_shift(a, o) + rck.CHECK_GROW)
    line = rpm.solve_point_mass(wps, v, a, o, tail_weight=o.tail_weight, geo=geo)
    assert np.linalg.norm(line.V[2]) < rpol.STOP_SPEED  # a full stop at the apex
    leg = lambda p, q: p + np.linspace(0, 1, 200)[:, None] * (q - p)  # noqa: E731
    sampled = [leg(corners[0], corners[1]), np.concatenate([leg(corners[1], corners[2]),
               leg(corners[2], corners[3])]), leg(corners[3], corners[4])]  # fmt: skip
    check = rck.LineChecks(world, SimpleNamespace(start=corners[0]), track, sampled, False, v)
    poly, shift = rck._clean(line, tau, check)
    kept, new, _, new_shift = rpol._unstopped(wps, line, poly, shift, (v, a, tau), o, geo, check)
    assert [w.kind for w in kept] == [rf.KIND_START, rf.KIND_GATE, rf.KIND_GATE, rf.KIND_END]
    assert new.lap + new_shift < line.lap + shift - 0.2
    assert rck._clean(new, tau, check) is not None


def test_a_narrowed_window_holds_its_crossing_from_the_next_solve_on(setup, spline):
    """A repair that narrows a window round an added waypoint (one near already) must move
    the crossing into it: a crossing left outside stays there (its compass steps only try
    points inside), the repair then changes nothing and the line runs out of repairs (lsy-level0
    and low-loop from the ground: 'skims the ground ... after 12 repairs')."""
    from planners.motion import racing_fast as rf
    from planners.motion import racing_point_mass as rpm

    track, world, plan = setup
    wps = rpm._waypoints(plan, world, spline, V_MAX, A_MAX, OPTIONS)
    point = np.array([-1.5, -0.3, 0.6])
    frame = np.eye(3)[[1, 0, 2]]
    narrowed = rpm._Waypoint(rf.KIND_PASS, point, frame, 0.01, vel=frame[1], offset=(0.2, -0.2))
    wps.insert(1, narrowed)
    line = rpm.solve_point_mass(wps, V_MAX, A_MAX, OPTIONS)
    assert np.abs(line.P[1] - point).max() <= 0.01 + 1e-9


def test_every_gate_the_line_misses_is_mended_in_the_same_round():
    """aer1217's order flown three times: the shaped line misses the same gate on every lap,
    and one repair round mends them all (windows round each), so the rounds do not grow with
    the laps (mended one a round, 12 gates took 4 rounds and 32 gates 8)."""
    from experiments.tracks import load_track
    from planners.motion.racing_line import fast_line

    base = load_track("aer1217")
    track = replace(base, order=base.order * 3)
    world = World.from_track(track)
    plan = plan_race(track, "biased-rrtstar", seed=0, budget=Budget(iterations=300), world=world)
    spline = build_trajectory(plan, world, TrajectorySettings(v_max=4.0, a_max=8.0))
    fast = fast_line(plan, world, 4.0, 8.0, RacingOptions(), spline)
    assert gates_passed(dense(fast.traj)[1], track) == list(track.order)
    assert fast.repairs <= 3


def test_the_vector_model_shortens_the_verified_line(setup, spline, line):
    """Re-timed by the two-phase vector profile and its velocities moved under it
    (`retimes`, `descents`), the line is faster than its box profiles as searched, and it is
    the line every test here checks (limits at every instant, the gates, the pole's side)."""
    _, world, plan = setup
    options = replace(OPTIONS, retimes=0)
    box, box_info = racing_trajectory(plan, world, V_MAX, A_MAX, options=options, spline=spline)
    retimed, retimed_info = racing_trajectory(
        plan, world, V_MAX, A_MAX, options=replace(OPTIONS, descents=0), spline=spline
    )
    traj, info = line
    assert info.point_mass_lap_s < retimed_info.point_mass_lap_s < box_info.point_mass_lap_s
    assert traj.lap_duration < retimed.lap_duration < box.lap_duration


def test_past_the_polish_limit_the_verified_line_is_returned_as_it_is(setup, spline, line):
    """`polish_limit_s` (a re-solve in flight under the replan's wall-clock wait): a line
    verified after it is returned without the dropped stops and the vector model, the same
    line as with both off, and still verified (the gates in order, no cut)."""
    track, world, plan = setup
    plain, plain_info = racing_trajectory(
        plan, world, V_MAX, A_MAX, options=replace(OPTIONS, unstops=0, retimes=0), spline=spline
    )
    late, late_info = racing_trajectory(
        plan, world, V_MAX, A_MAX, options=replace(OPTIONS, polish_limit_s=0.0), spline=spline
    )
    traj, info = line  # no limit: polished
    assert late_info.point_mass_lap_s == plain_info.point_mass_lap_s
    assert late.lap_duration == plain.lap_duration > traj.lap_duration
    pts = dense(late)[1]
    assert gates_passed(pts, track) == list(track.order)
    assert not world.segments_collide(pts[:-1], pts[1:]).any()


def test_a_failed_check_takes_back_the_vector_profiles_near_it(setup, spline, monkeypatch):
    """Where the vector-timed line fails a check (here: the first verification reports a
    failure at one instant), the changed segments within tau / 2 of it go back to their box
    profiles on the next try, the rest stay re-timed, and the result is verified."""
    from planners.motion import racing_checks as rck
    from planners.motion import racing_polish as rpol

    track, world, plan = setup
    seen = {}
    keep = rpol._vector_timed

    def spy(*args):
        seen["args"] = args
        return keep(*args)

    monkeypatch.setattr(rpol, "_vector_timed", spy)
    racing_trajectory(plan, world, V_MAX, A_MAX, options=OPTIONS, spline=spline)
    line, poly, shift, wp, off, limits, o, check = seen["args"]
    tau = limits[2]
    at = float(line.gate_times()[0])  # a failure at the first gate's crossing
    verified, calls = rck._verified, []

    def fails_once(new, tau_, check_):
        calls.append(new)
        return (None, np.array([at])) if len(calls) == 1 else verified(new, tau_, check_)

    monkeypatch.setattr(rpol, "_verified", fails_once)
    out, _, out_shift = keep(line, poly, shift, wp, off, limits, o, check)
    assert len(calls) == 2
    times = calls[0].times  # the failed try's
    near = (times[1:] >= at - tau / 2) & (times[:-1] <= at + tau / 2)
    assert near.any() and not near.all()
    assert np.array_equal(out.T[near], line.T[near])
    assert np.array_equal(out.phases[near], line.phases[near])
    assert out.gate_times()[-1] + out_shift < line.gate_times()[-1] + shift
    assert verified(out, tau, check)[0] is not None
