"""The speed scripts' old route (`experiments.perf.planner_targets.load_old_route`): the code
of the last commit before the compiled core, loaded from git history into this process, must
load and answer as the new code does, or the planner targets have no baseline to print."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from collision import World
from experiments.perf.planner_targets import OLD_REF, load_old_route
from experiments.tracks import load_track
from planners.gates import race_legs

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def old():
    has = subprocess.run(
        ["git", "-C", str(ROOT), "cat-file", "-e", f"{OLD_REF}^{{commit}}"], capture_output=True
    )
    if has.returncode != 0:
        pytest.skip(f"this checkout's history lacks {OLD_REF} (a shallow clone)")
    route, why = load_old_route(OLD_REF)
    assert route is not None, why
    return route


def test_the_old_route_answers_as_the_kernel(old):
    track = load_track("forest")
    rng = np.random.default_rng(0)
    new_world, old_world = World.from_track(track), old.World.from_track(track)
    lo, hi = new_world.arena_low, new_world.arena_high
    p0 = rng.uniform(lo, hi, (2000, 3))
    p1 = p0 + rng.uniform(-0.5, 0.5, (2000, 3))
    assert np.array_equal(old_world.segments_collide(p0, p1), new_world.segments_collide(p0, p1))


def test_the_old_route_plans_a_leg(old):
    track = load_track("forest")
    world = old.World.from_track(track)
    spec = old.registry.get_planner("biased-rrtstar")
    leg = race_legs(track)[0]
    problem = old.race.leg_problem(leg, world, old.problem.Budget(iterations=50), 1)
    result = spec.solve(problem, old.registry.resolve_params(spec, {}))
    assert result.iterations == 50
