"""Plan one leg of a track and print its waypoints as JSON (run in a subprocess by the tests,
e.g. under NUMBA_DISABLE_JIT=1): python -m tests.planners.leg_probe TRACK LEG ITERATIONS SEED."""

from __future__ import annotations

import json
import sys


def leg_waypoints(
    track_path: str, leg: int, iterations: int | None, seed: int, simplify: bool
) -> dict:
    from collision.world import World
    from experiments.tracks import load_track
    from planners.biased_rrtstar import DEFAULTS, solve
    from planners.legs import race_legs
    from planners.problem import Budget
    from planners.race import leg_problem

    track = load_track(track_path)
    world = World.from_track(track)
    problem = leg_problem(race_legs(track)[leg], world, Budget(iterations=iterations), seed)
    res = solve(problem, {**DEFAULTS, "simplify": simplify})
    return {
        "waypoints": res.waypoints.tolist(),
        "iterations": res.iterations,
        "checks": res.collision_checks,
        "nodes": res.nodes,
    }


if __name__ == "__main__":
    path, leg, its, seed, simplify = sys.argv[1:6]
    print(
        json.dumps(
            leg_waypoints(
                path, int(leg), int(its) if its != "none" else None, int(seed), simplify == "1"
            )
        )
    )
