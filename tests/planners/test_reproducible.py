"""Same track, planner, parameters and seed under an iteration budget: identical waypoints in
two separate processes."""

from __future__ import annotations

import pytest

from experiments.tracks import shipped_tracks


def _track() -> str:
    # a track with poles between the gates, so the legs are not straight lines
    return next(p for p in shipped_tracks() if p.endswith("low-loop.toml"))


def test_prm_roadmap_does_not_depend_on_the_clock():
    """PRM*'s own constructRoadmap switches from growing to expanding after 0.4 s: a slow
    checker (a busy machine) gave another roadmap for the same seed and budget. The phases are
    counted in iterations now, so a checker 5 ms slower per state changes nothing."""
    import time

    from collision.world import World
    from experiments.tracks import load_track
    from planners.legs import race_legs
    from planners.problem import Budget
    from planners.race import leg_problem
    from planners.registry import get_planner

    class SlowWorld(World):
        def point_collides(self, p):
            time.sleep(0.005)
            return super().point_collides(p)

    track = load_track(_track())
    leg = race_legs(track)[1]
    spec = get_planner("ompl-prmstar")
    params = dict(spec.defaults)
    results = []
    for world in (World.from_track(track), SlowWorld.from_track(track)):
        res = spec.solve(leg_problem(leg, world, Budget(iterations=300), 5), params)
        results.append(
            (res.waypoints.round(12).tolist(), res.iterations, res.collision_checks, res.nodes)
        )
    assert results[0] == results[1]
    assert results[0][1] > 0 and results[0][3] > 0


def test_the_convergence_rule_parameters_are_bounded():
    """converge_every = 0 or a negative cap was a traceback inside the compiled planner; now
    each is one line naming the key."""
    from planners.errors import ConfigError
    from planners.registry import get_planner, resolve_params

    spec = get_planner("biased-rrtstar")
    for key, bad in (
        ("converge_every", 0),
        ("converge_patience", -1),
        ("converge_tol", 1.0),
        ("converge_cap", -5),
    ):
        with pytest.raises(ConfigError) as e:
            resolve_params(spec, {key: bad}, "c.toml", "planner")
        assert len(e.value.lines) == 1 and f"planner.{key}" in e.value.lines[0]
