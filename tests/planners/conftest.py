"""Fixtures the planners' tests share."""

from __future__ import annotations

import pytest

from collision.world import World
from experiments.tracks import load_track
from planners.motion.trajectory import build_trajectory
from planners.problem import Budget
from planners.race import plan_race


@pytest.fixture(scope="module")
def level2():
    """lsy level 2's nominal world, its race plan (seed 0, 2000 iterations) and the spline."""
    nominal = load_track("lsy-level2").nominal()
    world = World.from_track(nominal)
    plan = plan_race(nominal, "biased-rrtstar", {}, seed=0, budget=Budget(iterations=2000))
    return plan, world, build_trajectory(plan, world)
