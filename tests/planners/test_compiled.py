"""The compiled planner and shortening: the convergence default, the shortcut's guarantees,
and the same waypoints across processes and with the JIT switched off."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from collision import World
from collision.fcl_backend import FclWorld
from collision.gates import gates_passed
from experiments.tracks import load_track, shipped_tracks
from planners.biased_rrtstar import DEFAULTS
from planners.legs import race_legs
from planners.problem import Budget, path_length
from planners.race import leg_problem, plan_race
from planners.registry import get_planner, resolve_params
from planners.shortcut import shorten
from tests.planners.leg_probe import leg_waypoints

TRACKS = shipped_tracks()
LOW_LOOP = next(p for p in TRACKS if p.endswith("low-loop.toml"))
FOREST = next(p for p in TRACKS if p.endswith("forest.toml"))


@pytest.mark.parametrize("track_path", TRACKS, ids=lambda p: p.rsplit("/", 1)[-1])
def test_convergence_default_stops_and_returns_a_valid_path(track_path):
    from experiments.tracks.validate import planned_track

    track = planned_track(load_track(track_path))  # lsy level 2 closes under inflation
    plan = plan_race(track, "biased-rrtstar", seed=2, budget=Budget())
    assert plan.solved, plan.failure
    cap = DEFAULTS["converge_cap"]
    assert all(r.solved and 1 <= r.iterations < cap for r in plan.results)
    pts = plan.waypoints
    assert not FclWorld.from_track(track).segments_collide(pts[:-1], pts[1:]).any()
    assert gates_passed(pts, track) == list(track.order)
    # what it returns is the tree's best path shortened: never longer than that path, and
    # the race no longer than a raw 2,000-iteration one
    for res in plan.results:
        raw_best = min(c for _, _, c in res.progress[:-1]) if len(res.progress) > 1 else math.inf
        assert res.length <= raw_best + 1e-9
    capped = plan_race(track, "biased-rrtstar", seed=2, budget=Budget(iterations=2000))
    assert plan.length <= capped.length


def test_ompl_planners_keep_their_iteration_default_without_a_budget():
    track = load_track(LOW_LOOP)
    world = World.from_track(track)
    leg = next(leg for leg in race_legs(track) if world.segment_collides(leg.start, leg.goal))
    spec = get_planner("ompl-rrtstar")
    res = spec.solve(leg_problem(leg, world, Budget(), 1), resolve_params(spec, {}))
    assert res.solved and res.iterations == 2001  # the 2001st evaluation stops it


@pytest.fixture(scope="module")
def raw_paths():
    """(track, waypoints) of blocked legs: ours at a small budget and OMPL RRTConnect's."""
    out = []
    for path in TRACKS:
        track = load_track(path)
        world = World.from_track(track)
        for name in ("biased-rrtstar", "ompl-rrtconnect"):
            spec = get_planner(name)
            for leg in race_legs(track):
                if not world.segment_collides(leg.start, leg.goal):
                    continue
                res = spec.solve(
                    leg_problem(leg, world, Budget(iterations=300), 4), resolve_params(spec, {})
                )
                if res.solved:
                    out.append((path, res.waypoints))
    return out


def test_shortcut_keeps_the_path_free_and_never_longer(raw_paths):
    assert len(raw_paths) > 10
    fcl = {}
    shorter = 0
    for path, way in raw_paths:
        track = load_track(path)
        world = World.from_track(track)
        fcl_world = fcl.setdefault(path, FclWorld.from_track(track))
        for seed in (0, 1):
            short = shorten(way, world, seed)
            assert np.array_equal(short[0], way[0]) and np.array_equal(short[-1], way[-1])
            assert not fcl_world.segments_collide(short[:-1], short[1:]).any()
            assert path_length(short) <= path_length(way) + 1e-9
            shorter += path_length(short) < path_length(way) - 1e-3
            again = shorten(way, world, seed)
            assert np.array_equal(again, short)  # seeded: the same answer every time
    assert shorter >= len(raw_paths)  # it does shorten (an identity would pass the rest)


def test_shortcut_counts_its_checks(raw_paths):
    path, way = raw_paths[0]
    world = World.from_track(load_track(path))
    before = world.segment_checks
    shorten(way, world, 0)
    assert world.segment_checks > before


@pytest.mark.integration
@pytest.mark.parametrize(("iterations", "simplify"), [("150", "1"), ("none", "0")])
def test_plain_python_gives_the_compiled_waypoints(iterations, simplify):
    """NUMBA_DISABLE_JIT=1 runs the same code as Python: the same floats, the same tree."""
    args = [LOW_LOOP, "1", iterations, "3", simplify]
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    run = subprocess.run(
        [sys.executable, "-m", "tests.planners.leg_probe", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    plain = json.loads(run.stdout)
    compiled = leg_waypoints(
        LOW_LOOP, 1, None if iterations == "none" else int(iterations), 3, simplify == "1"
    )
    assert plain == compiled
    assert len(compiled["waypoints"]) >= 3  # a blocked leg: the test compares real trees


def test_the_compiled_loop_takes_and_returns_named_tuples():
    """`plan_leg` takes the leg and its settings whole (`LegInput`, `LegParams`) and returns a
    `LegOutcome` by name; `solve` is a thin reader of it (the same waypoints)."""
    from planners.biased_rrtstar import solve
    from planners.rrtstar_core import (
        STATUS_OK,
        LegInput,
        LegOutcome,
        LegParams,
        plan_leg,
        tree_path,
    )
    from planners.shortcut import ATTEMPTS, JUDGE_ATTEMPTS, JUDGE_PATIENCE, PATIENCE

    track = load_track(LOW_LOOP)
    world = World.from_track(track)
    problem = leg_problem(race_legs(track)[1], world, Budget(iterations=300), 3)
    start, goal = np.asarray(problem.leg.start, float), np.asarray(problem.leg.goal, float)
    leg = LegInput(
        start, goal, world.arena_low.astype(float), world.arena_high.astype(float), 3, math.nan
    )
    prm = LegParams(
        seed=problem.seed % 2**32,
        max_it=300,
        t_origin=0.0,
        time_limit=math.inf,
        goal_bias=DEFAULTS["goal_bias"],
        step=DEFAULTS["range"],
        k_rrg=DEFAULTS["rewire_factor"] * math.e * (1.0 + 1.0 / 3),
        informed=False,
        goal_first=True,
        delay_rewire=False,
        stop_at_straight=True,
        converge=False,
        conv_every=20,
        conv_patience=100,
        conv_tol=0.005,
        judge_attempts=JUDGE_ATTEMPTS,
        judge_patience=JUDGE_PATIENCE,
        sc_attempts=ATTEMPTS,
        sc_patience=PATIENCE,
    )
    out = plan_leg(leg, world.geometry, prm)
    assert isinstance(out, LegOutcome) and out.status == STATUS_OK and out.goal_parent >= 0
    assert out.iterations <= 300 and out.n == len(out.pts) == len(out.parent)
    way = tree_path(out.pts, out.parent, out.goal_parent, goal)
    assert np.array_equal(way, solve(problem, DEFAULTS).waypoints)
