"""The race path on lsy's clock (`planners.motion.racing_ground`): from rest on the ground, the
takeoff part of the trajectory, and on past the last gate."""

from __future__ import annotations

import numpy as np
import pytest

from collision.world import World
from experiments.tracks import load_track
from planners.motion.racing_ground import LIFT_M, ground_path, lsy_plan, run_out
from planners.motion.trajectory import build_trajectory
from planners.problem import Budget
from planners.race import plan_race


@pytest.fixture(scope="module")
def level2():
    track = load_track("lsy-level2").nominal()
    world = World.from_track(track)
    plan = plan_race(track, "biased-rrtstar", {}, seed=0, budget=Budget(iterations=300))
    assert plan.solved
    return track, world, plan


def test_the_path_starts_on_the_ground_and_keeps_its_gates(level2):
    track, world, plan = level2
    start = np.asarray(track.start_pos, dtype=float)
    w, segs = ground_path(plan.waypoints, plan.gate_segments, start, world)
    assert np.allclose(w[0], start) and np.allclose(w[1], start + [0, 0, LIFT_M])
    assert len(segs) == len(plan.gate_segments)
    for (a, b), (a0, b0) in zip(segs, plan.gate_segments, strict=True):
        assert np.allclose(w[a], plan.waypoints[a0]) and np.allclose(w[b], plan.waypoints[b0])
    assert not world.segments_collide(w[:-1], w[1:]).any()
    # the takeoff point is skipped: the lift sees the first gate's entry
    assert len(w) - len(plan.waypoints) == 2 - segs[0][0] + plan.gate_segments[0][0]


def test_the_run_out_goes_on_through_the_last_gate(level2):
    _, world, plan = level2
    w, segs = run_out(plan.waypoints, plan.gate_segments, world)
    assert len(w) == len(plan.waypoints) + 1 and segs == tuple(plan.gate_segments)
    a, b = plan.gate_segments[-1]
    through = plan.waypoints[b] - plan.waypoints[a]
    beyond = w[-1] - plan.waypoints[b]
    assert np.linalg.norm(np.cross(through, beyond)) < 1e-9 and np.dot(through, beyond) > 0
    assert not world.segments_collide(w[-2:-1], w[-1:])[0]
    # a path that does not end at the last gate's exit (a goal leg follows) is left alone
    w2, _ = run_out(np.vstack([plan.waypoints, plan.waypoints[-1] + 0.1]), segs, world)
    assert len(w2) == len(plan.waypoints) + 1


def test_the_trajectory_starts_at_rest_on_the_ground(level2):
    track, world, plan = level2
    air = build_trajectory(plan, world)
    ground = build_trajectory(lsy_plan(plan, world), world)
    pos, vel, _ = ground.states(0.0)
    assert np.allclose(pos[0], track.start_pos) and np.allclose(vel[0], 0.0)
    assert len(ground.gate_times) == len(air.gate_times) == len(track.order)
    # the climb is flown, not a separate takeoff: the lap from the ground is longer than from
    # the hover point, but by far less than the 2 s takeoff it replaces
    assert air.lap_duration < ground.lap_duration < air.lap_duration + 1.0
    assert lsy_plan(plan, world, ground=False, finish=False) is plan


def test_the_racing_line_climbs_before_it_turns(level2):
    """From the ground the line keeps near the start until it has climbed: leaning into a
    sideways dash at 1.5 cm the drone touched the ground (lsy level 2, every trial)."""
    from planners.motion.racing_shaping import GROUND_CLEAR, GROUND_REACH
    from planners.motion.settings import TrajectorySettings

    track, world, plan = level2
    line = build_trajectory(lsy_plan(plan, world), world, TrajectorySettings(method="time-optimal"))
    assert line.method == "time-optimal", line.info.get("fallback")
    pos, _, _ = line.states(np.linspace(0.0, line.duration, 4000))
    start = np.asarray(track.start_pos, dtype=float)
    low = pos[:, 2] < start[2] + GROUND_CLEAR
    assert low[0] and not low[-1]
    assert np.linalg.norm(pos[low, :2] - start[:2], axis=1).max() <= GROUND_REACH + 1e-9
