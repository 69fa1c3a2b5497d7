"""Every available planner on every shipped track under an iteration budget."""

from __future__ import annotations

import numpy as np
import pytest

from collision import World
from collision.fcl_backend import FclWorld
from collision.gates import gates_passed
from experiments.tracks import load_track, shipped_tracks
from planners.problem import Budget
from planners.race import plan_race
from planners.registry import available_planner_names

ITERATIONS = 2000
# LBKPIECE1 needs more on the forest since its poles grow by the diagonal of their +-0.1 m
# x, y bounds (0.141 m, issue 19) instead of 0.1 m: seeds 1-3 solve with 3000, not all with 2000
BUDGET = {"ompl-lbkpiece1": 3000}


@pytest.mark.parametrize("track_path", shipped_tracks(), ids=lambda p: p.rsplit("/", 1)[-1])
@pytest.mark.parametrize("planner", available_planner_names())
def test_every_leg_solved_free_under_fcl_and_gates_in_order(planner, track_path):
    from experiments.tracks.validate import planned_track

    track = planned_track(load_track(track_path))  # lsy level 2 closes under inflation
    iterations = BUDGET.get(planner, ITERATIONS)
    plan = plan_race(track, planner, seed=1, budget=Budget(iterations=iterations))
    assert plan.solved, plan.failure
    assert all(r.solved for r in plan.results)
    assert all(r.iterations <= iterations + 1 for r in plan.results)
    pts = plan.waypoints
    assert np.allclose(pts[0], track.takeoff_point)
    if track.goal is not None:
        assert np.allclose(pts[-1], track.goal)
    fcl_world = FclWorld.from_track(track)
    assert not fcl_world.segments_collide(pts[:-1], pts[1:]).any()
    assert gates_passed(pts, track) == list(track.order)
    # every leg's own path joins its ends, and the gate segments join the legs
    for leg, res in zip(plan.legs, plan.results, strict=True):
        assert np.allclose(res.waypoints[0], leg.start) and np.allclose(res.waypoints[-1], leg.goal)
        assert res.length == pytest.approx(
            np.linalg.norm(np.diff(res.waypoints, axis=0), axis=1).sum()
        )
        assert res.collision_checks > 0
    assert len(plan.gate_segments) == len(track.order)
    world = World.from_track(track)
    for i, j in plan.gate_segments:
        assert j == i + 1
        assert not world.segment_collides(pts[i], pts[j])
