"""The racing line from the ground (lsy's clock): a straight climb, then the searched line."""

from __future__ import annotations

import numpy as np
import pytest

from collision.world import World
from experiments.tracks import load_track
from planners.motion.racing_ground import lsy_plan
from planners.motion.racing_shaping import CLIMB_M
from planners.motion.racing_types import RacingOptions
from planners.motion.settings import TrajectorySettings
from planners.motion.trajectory import build_trajectory
from planners.problem import Budget
from planners.race import plan_race

# the Crazyflie's collective thrust and lean with the flight's headroom (`racing_options()`)
VEHICLE = RacingOptions(thrust_accel_max=18.76, max_tilt=0.873)


@pytest.mark.parametrize("name", ["lsy-level0", "lsy-level2"])
def test_the_line_from_the_ground_climbs_straight_up_then_races(name):
    """With the vehicle's limits a search started on the ground traded the climb against the
    turn per axis, skimmed the ground sideways and, after its repairs, fell back to the spline
    on both lsy tracks; the climb in front of the line keeps it vertical up to CLIMB_M."""
    track = load_track(name).nominal()
    world = World.from_track(track)
    plan = plan_race(track, "biased-rrtstar", {}, seed=0, budget=Budget(iterations=2000))
    assert plan.solved
    ground = lsy_plan(plan, world)
    limits = TrajectorySettings(method="time-optimal")
    line = build_trajectory(ground, world, limits, racing=VEHICLE)
    assert line.method == "time-optimal", line.info.get("fallback_reason")
    spline = build_trajectory(ground, world, TrajectorySettings())
    assert line.lap_duration < spline.lap_duration
    start = np.asarray(track.start_pos, dtype=float)
    pos, vel, _ = line.states(np.linspace(0.0, line.duration, 20000))
    assert np.allclose(pos[0], start) and np.allclose(vel[0], 0.0, atol=1e-9)
    # the point mass climbs straight up CLIMB_M; the shaping's averaging keeps the flown line
    # within a few millimetres of the vertical below it (the verified rule allows 3 cm)
    low = pos[:, 2] < start[2] + CLIMB_M
    assert low[0] and not low[-1]
    assert np.linalg.norm(pos[low, :2] - start[:2], axis=1).max() < 0.005
