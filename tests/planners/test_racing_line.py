"""The racing line: around a pole the straight line hits, limits at every instant, gates in order
through the shrunk opening, clear failures, reproducible, a reported fallback, one flight."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from collision.fcl_backend import FclWorld
from collision.gates import gates_passed
from collision.track import PREDEFINED_GATE_TYPES, Arena, Gate, Margins, Obstacle, Track
from collision.world import World
from planners.errors import PlanningError
from planners.problem import Budget
from planners.race import plan_race
from planners.racing_line import RacingOptions, racing_trajectory
from planners.racing_nlp import GRAVITY
from planners.trajectory import build_trajectory

V_MAX, A_MAX = 3.0, 6.0
THRUST = 18.0  # m/s^2 of collective thrust per mass: binds when the line climbs hard
OPTIONS = RacingOptions(node_spacing=0.2, thrust_accel_max=THRUST, max_tilt=np.radians(50))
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
    return build_trajectory(plan, world, v_max=V_MAX, a_max=A_MAX)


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
    assert info.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    _, pts = dense(traj)
    fcl_world = FclWorld.from_track(track)
    assert not fcl_world.segments_collide(pts[:-1], pts[1:]).any()
    assert traj.min_clearance_m >= 0


def test_limits_hold_at_every_instant(line):
    traj, info = line
    t, _ = dense(traj)
    _, vel, acc = traj.states(t)
    tol = 1 + 1e-3
    assert np.linalg.norm(vel, axis=1).max() <= V_MAX * tol
    assert np.linalg.norm(acc, axis=1).max() <= A_MAX * tol
    thrust = acc + np.array([0.0, 0.0, GRAVITY])
    assert np.linalg.norm(thrust, axis=1).max() <= THRUST * tol
    # the jerk is constant on each interval: its value at every interval's midpoint is all of it
    x = traj.curve.poly.x
    jerk = traj.curve.poly(0.5 * (x[:-1] + x[1:]), 3)
    assert np.linalg.norm(jerk, axis=1).max() <= info.jerk_max * tol
    # continuous acceleration: both sides of every node agree
    left, right = traj.curve.poly(x[1:-1] - 1e-9, 2), traj.curve.poly(x[1:-1] + 1e-9, 2)
    assert np.abs(left - right).max() < 1e-5
    # starts from the takeoff hover and ends at rest
    assert np.allclose(vel[[0, -1]], 0, atol=1e-6) and np.allclose(acc[[0, -1]], 0, atol=1e-6)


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


def test_faster_than_the_spline_and_bound_reported(spline, line):
    traj, info = line
    assert traj.lap_duration < spline.lap_duration
    assert info.point_mass_lap_s is not None and info.point_mass_lap_s > 0
    assert info.ratio == pytest.approx(traj.lap_duration / info.point_mass_lap_s)
    assert traj.method == "time-optimal" and traj.info["iterations"] == info.iterations


def test_same_inputs_same_line(setup, spline, line):
    track, world, plan = setup
    again, _ = racing_trajectory(
        plan, world, V_MAX, A_MAX, options=OPTIONS, spline=spline, point_mass=False
    )
    a, b = line[0].curve.poly, again.curve.poly
    assert np.array_equal(a.x, b.x) and np.array_equal(a.c, b.c)


def test_an_opening_the_inflation_closes_is_refused(setup, spline):
    _, world, plan = setup
    closed = replace(plan, track=pole_track(Margins(safety=0.1, gate_uncertainty=0.12)))
    with pytest.raises(PlanningError, match="gate 1's opening 0.4 m shrunk by the inflation"):
        racing_trajectory(closed, world, V_MAX, A_MAX, options=OPTIONS, spline=spline)


def test_limits_too_low_to_pass_a_gate_fail_clearly(setup, spline):
    _, world, plan = setup
    with pytest.raises(PlanningError, match="cannot hold the drone up"):
        racing_trajectory(
            plan, world, V_MAX, A_MAX, spline=spline, options=replace(OPTIONS, thrust_accel_max=9.0)
        )
    # reaching 1.4 m/s through gate 1 needs ~20 m at 0.05 m/s^2: IPOPT finds no line
    slow = replace(OPTIONS, min_gate_speed=1.4, max_iter=150, rounds=1)
    with pytest.raises(PlanningError) as e:
        racing_trajectory(
            plan,
            world,
            1.5,
            0.05,
            options=slow,
            spline=build_trajectory(plan, world, v_max=1.5, a_max=0.05),
        )
    assert len(e.value.lines) == 1 and "IPOPT failed: Infeasible" in e.value.lines[0]


def test_the_fallback_to_the_spline_is_reported(setup):
    _, world, plan = setup
    impossible = replace(OPTIONS, min_gate_speed=1.4, max_iter=150, rounds=1)
    traj = build_trajectory(
        plan, world, v_max=1.5, a_max=0.05, method="time-optimal", racing=impossible
    )
    assert traj.method == "spline"
    assert traj.info["requested"] == "time-optimal"
    assert "IPOPT failed" in traj.info["fallback"]
    with pytest.raises(PlanningError):
        build_trajectory(
            plan,
            world,
            v_max=1.5,
            a_max=0.05,
            method="time-optimal",
            racing=impossible,
            fallback=False,
        )
