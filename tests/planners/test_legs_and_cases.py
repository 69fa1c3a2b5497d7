"""Gate legs, one-way gates, repeats, unsolvable legs, unknown planners (the CLI and configs:
tests/experiments/test_cli_plan.py)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from collision import World
from collision.gates import gates_passed, valid_crossings
from experiments.tracks import default_track_path, load_track
from planners.legs import approach_points, race_legs
from planners.problem import Budget
from planners.race import plan_race, plan_to_dict
from planners.registry import UnknownPlanner, get_planner, planner_names

FAST = Budget(iterations=600)


def _with_gate(track, gate_id, **changes):
    gates = tuple(dataclasses.replace(g, **changes) if g.id == gate_id else g for g in track.gates)
    return dataclasses.replace(track, gates=gates)


def test_legs_follow_the_seed_decomposition(track):
    legs = race_legs(track, 0.3)
    assert len(legs) == len(track.order) + 1
    assert np.allclose(legs[0].start, track.takeoff_point) and legs[0].from_label == "takeoff"
    assert legs[-1].to_label == "goal" and np.allclose(legs[-1].goal, track.goal)
    current = track.takeoff_point
    for leg, gid in zip(legs, track.order, strict=False):
        gate = track.gate(gid)
        before, after = approach_points(gate, 0.3)
        near, far = (
            (before, after)
            if (np.linalg.norm(before - current) <= np.linalg.norm(after - current))
            else (after, before)
        )
        assert np.allclose(leg.start, current) and np.allclose(leg.goal, near)
        assert leg.to_label == f"gate {gid}"
        assert np.linalg.norm(near - np.asarray(gate.center)) == pytest.approx(0.3)
        current = far
    assert np.allclose(legs[-1].start, current)


def test_approach_distance_is_configurable(track):
    plan = plan_race(track, "ompl-rrtconnect", budget=FAST, approach=0.5)
    for i, j in plan.gate_segments:
        assert np.linalg.norm(plan.waypoints[j] - plan.waypoints[i]) == pytest.approx(1.0)


def test_repeated_order(track):
    repeated = dataclasses.replace(track, order=(1, 3, 4, 2, 1, 4))
    legs = race_legs(repeated)
    assert [leg.to_label for leg in legs] == [
        "gate 1",
        "gate 3",
        "gate 4",
        "gate 2",
        "gate 1",
        "gate 4",
        "goal",
    ]
    plan = plan_race(repeated, "biased-rrtstar", budget=FAST)
    assert plan.solved, plan.failure
    assert gates_passed(plan.waypoints, repeated) == [1, 3, 4, 2, 1, 4]


def test_one_way_gate_approached_from_behind(track):
    """Gate 1 turned round and made one-way: the takeoff is on its +n side, so the leg must go
    around to the -n approach point and the path must cross along +n."""
    turned = _with_gate(track, 1, yaw=math.pi, one_way=True)
    gate = turned.gate(1)
    before, after = approach_points(gate)
    takeoff = turned.takeoff_point
    assert np.linalg.norm(after - takeoff) < np.linalg.norm(before - takeoff)  # from behind
    legs = race_legs(turned)
    assert np.allclose(legs[0].goal, before) and np.allclose(legs[1].start, after)
    for planner in ("biased-rrtstar", "ompl-rrtstar"):
        plan = plan_race(turned, planner, budget=Budget(iterations=1500))
        assert plan.solved, plan.failure
        crossings = valid_crossings(plan.waypoints, gate)
        assert crossings and all(c.direction > 0 for c in crossings)
        assert gates_passed(plan.waypoints, turned) == list(turned.order)
        # the same path would not pass if the gate were one-way the other way round
        flipped = _with_gate(turned, 1, yaw=0.0)
        assert gates_passed(plan.waypoints, flipped) != list(turned.order) or valid_crossings(
            plan.waypoints, flipped.gate(1)
        )


@pytest.mark.parametrize("planner", ["biased-rrtstar", "ompl-rrtstar", "ompl-rrtconnect"])
def test_goal_inside_a_pole_is_unsolved_not_a_crash(track, planner):
    pole = track.obstacles[2]
    trapped = dataclasses.replace(track, goal=(pole.pos[0], pole.pos[1], 0.5))
    plan = plan_race(trapped, planner, budget=FAST)
    assert not plan.solved
    assert [r.solved for r in plan.results] == [True] * len(track.order) + [False]
    last = plan.results[-1]
    assert "goal" in last.failure and math.isnan(last.length) and len(last.waypoints) == 0
    data = plan_to_dict(plan)
    assert data["legs"][-1]["solved"] is False and data["legs"][-1]["length"] is None
    assert gates_passed(plan.waypoints, trapped) == list(track.order)  # the solved prefix


def test_unknown_planner_is_one_line_listing_valid_names():
    with pytest.raises(UnknownPlanner) as e:
        get_planner("rrt-magic")
    assert len(e.value.lines) == 1
    for name in ("biased-rrtstar", "ompl-rrtstar", "ompl-rrtconnect"):
        assert name in e.value.lines[0]
    assert set(planner_names()) >= {
        "biased-rrtstar",
        "ompl-rrtstar",
        "ompl-informedrrtstar",
        "ompl-bitstar",
        "ompl-prmstar",
        "ompl-fmt",
        "ompl-sorrtstar",
    }


def test_unavailable_planner_says_why():
    with pytest.raises(UnknownPlanner, match="unavailable: .*segfault"):
        get_planner("ompl-aorrtc")


def test_two_dimensional_planning_stays_at_the_leg_height(track):
    plan = plan_race(track, "biased-rrtstar", budget=FAST, dims=2)
    assert plan.solved, plan.failure
    for leg, res in zip(plan.legs, plan.results, strict=True):
        assert np.allclose(res.waypoints[:, 2], leg.start[2])
    plan_o = plan_race(track, "ompl-rrtstar", budget=FAST, dims=2)
    assert plan_o.solved and np.allclose(plan_o.waypoints[:, 2], track.takeoff_point[2])


def test_biased_rrtstar_tree_simplify_and_informed():
    track = load_track(default_track_path().replace("aer1217.toml", "forest.toml"))
    world = World.from_track(track)
    raw = plan_race(track, "biased-rrtstar", seed=2, budget=Budget(iterations=800), world=world)
    short = plan_race(
        track, "biased-rrtstar", seed=2, budget=Budget(iterations=800), world=world, simplify=True
    )
    informed = plan_race(
        track,
        "biased-rrtstar",
        {"informed": True},
        seed=2,
        budget=Budget(iterations=800),
        world=world,
    )
    assert raw.solved and short.solved and informed.solved
    assert short.length < raw.length
    res = raw.results[1]
    assert res.tree is not None and res.tree.shape[1:] == (2, 3) and len(res.tree) >= res.nodes - 1
    assert not world.segments_collide(res.tree[:, 0], res.tree[:, 1]).any()
    costs = [c for _, _, c in res.progress]
    assert costs == sorted(costs, reverse=True) and costs[-1] == pytest.approx(res.length)
    assert res.first_solution_s <= res.time_s
