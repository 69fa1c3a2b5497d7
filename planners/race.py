"""The race: gate legs planned one by one by a named planner, joined with the gate segments.

Legs follow the seed's decomposition (`planners.legs.race_legs`). The joined path is checked
before it is returned: every segment free under the world, and the contract's crossing rule
(`collision.gates.gates_passed`) passing every gate of the order, in order.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from collision.gates import gates_passed
from collision.track import DEFAULT_DIMS, Track
from collision.world import World
from planners.errors import InputError
from planners.finite import finite
from planners.legs import DEFAULT_APPROACH, race_legs
from planners.problem import Budget, Leg, LegProblem, LegResult, path_length
from planners.registry import get_planner, resolve_params
from planners.settings import DEFAULT_PLANNER, PlanSettings, validate
from planners.warmup import straight_free, warm_up


@dataclass(frozen=True)
class RacePlan:
    """A planned race: every leg's result and the joined path (`to_dict()`: the plan JSON)."""

    track: Track
    planner: str
    params: Mapping[str, Any]
    seed: int
    budget: Budget
    legs: tuple[Leg, ...]
    results: tuple[LegResult, ...]
    waypoints: np.ndarray  # (M, 3) the whole race path, takeoff point .. goal / last exit;
    #                        when a leg is unsolved, the free prefix up to that leg's start
    gate_segments: tuple[tuple[int, int], ...]  # (i, i+1) rows through each gate, race order
    solved: bool
    length: float
    dims: int = DEFAULT_DIMS
    failure: str = ""
    trivial: tuple[bool, ...] = ()  # per leg: its straight segment is free (every planner ties)
    warmup_s: float = 0.0  # this process's one-time costs, paid before leg 0's clock started

    def to_dict(self) -> dict:
        return plan_to_dict(self)


def leg_seed(seed: int, index: int) -> int:
    """A leg's own seed, derived from the user's seed and the leg index (never 0 for OMPL)."""
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1)[0] % 2**31) or 1


def leg_problem(
    leg: Leg, world: World, budget: Budget, seed: int, dims: int = DEFAULT_DIMS
) -> LegProblem:
    """The problem handed to a planner; in 2D the leg is planned at its ends' common height."""
    altitude = None
    if dims == 2:
        z0, z1 = float(leg.start[2]), float(leg.goal[2])
        if abs(z0 - z1) > 1e-9:
            raise InputError(
                f"--dims 2: leg {leg.from_label} -> {leg.to_label} changes height "
                f"({z0:.3f} m -> {z1:.3f} m); 2D planning needs both ends at one altitude"
            )
        altitude = z0
    return LegProblem(leg, world, budget, leg_seed(seed, leg.index), dims, altitude)


def plan_race(
    track: Track,
    planner: str = DEFAULT_PLANNER,
    params: Mapping | None = None,
    seed: int = 0,
    budget: Budget | None = None,
    *,
    iterations: int | None = None,
    time_limit: float | None = None,
    world: World | None = None,
    approach: float = DEFAULT_APPROACH,
    simplify: bool = False,
    dims: int = DEFAULT_DIMS,
) -> RacePlan:
    """Plan every leg of `track` with `planner` and join them through the gates.

    The budget per leg is `iterations` and/or `time_limit` (or a `Budget`); with neither, the
    planner's own stopping rule. Every argument is checked (`PlanSettings`, the planner's
    declared parameters) before any work: a wrong one is a `ConfigError`.
    """
    if budget is not None:
        if iterations is not None or time_limit is not None:
            raise InputError("plan_race: give a budget or iterations/time_limit, not both")
        iterations, time_limit = budget.iterations, budget.time_limit
    s = validate(
        PlanSettings,
        {
            "planner": planner,
            "params": dict(params or {}),
            "seed": seed,
            "iterations": iterations,
            "time_limit": time_limit,
            "approach": approach,
            "simplify": simplify,
            "dims": dims,
        },
        "plan_race",
    )
    return plan_with(track, s, world)


def plan_with(track: Track, s: PlanSettings, world: World | None = None) -> RacePlan:
    """`plan_race` from settings already validated (the command line, the sweep, the service)."""
    planner, seed, approach, simplify, dims = s.planner, s.seed, s.approach, s.simplify, s.dims
    budget = Budget(s.iterations, s.time_limit)
    spec = get_planner(planner)
    resolved = resolve_params(spec, s.params, "plan_race", "params")
    if simplify and "simplify" in resolved:
        resolved["simplify"] = True
    world = world if world is not None else World.from_track(track)
    legs = race_legs(track, approach)
    problems = [leg_problem(leg, world, budget, seed, dims) for leg in legs]
    trivial = tuple(straight_free(p.leg, world, p.dims, p.altitude) for p in problems)
    warmup_s = warm_up(spec, resolved, problems, trivial)
    results: list[LegResult] = [spec.solve(p, resolved) for p in problems]
    waypoints, gate_segments, failure = join_legs(track, legs, results, approach)
    solved = not failure
    if solved:
        failure = check_race_path(waypoints, track, world)
        solved = not failure
    return RacePlan(
        track,
        planner,
        resolved,
        seed,
        budget,
        tuple(legs),
        tuple(results),
        waypoints,
        gate_segments,
        solved,
        path_length(waypoints) if solved else math.nan,
        dims,
        failure,
        trivial,
        warmup_s,
    )


def join_legs(
    track: Track, legs: list[Leg], results: list[LegResult], approach: float
) -> tuple[np.ndarray, tuple[tuple[int, int], ...], str]:
    """The legs' paths joined through the gates: (waypoints, gate segments, failure). A leg
    starting at a gate's exit follows one ending at its entry; with no goal the path ends at
    the last gate's exit (when the legs reach the order's last gate)."""
    pts: list[np.ndarray] = []
    gate_segments: list[tuple[int, int]] = []
    failure = ""
    rows = 0
    for leg, res in zip(legs, results, strict=True):
        if not res.solved:
            # the path so far runs to this leg's start (through the gate before it, if any)
            failure = f"leg {leg.index} ({leg.from_label} -> {leg.to_label}) unsolved"
            if pts:
                gate_segments.append((rows - 1, rows))
            pts.append(np.asarray(leg.start, dtype=float)[None, :])
            break
        wp = np.asarray(res.waypoints, dtype=float)
        if pts:  # the previous leg ended at a gate's entry, this one starts at its exit
            gate_segments.append((rows - 1, rows))
        pts.append(wp)
        rows += len(wp)
    else:
        if legs and track.goal is None:  # no goal: the race ends at the last gate's exit
            last_exit = _last_exit(track, legs, approach)
            gate_segments.append((rows - 1, rows))
            pts.append(last_exit[None, :])
    waypoints = np.concatenate(pts, axis=0) if pts else np.zeros((0, 3))
    return waypoints, tuple(gate_segments), failure


def _last_exit(track: Track, legs: list[Leg], approach: float) -> np.ndarray:
    from planners.legs import gate_passage

    gate = track.gate(track.order[-1])
    return gate_passage(gate, legs[-1].goal, approach)[1]


def check_race_path(waypoints: np.ndarray, track: Track, world: World) -> str:
    """ "" when the path is free and passes every gate in order, else what is wrong."""
    if len(waypoints) >= 2:
        hits = world.segments_collide(waypoints[:-1], waypoints[1:])
        world.segment_checks -= len(waypoints) - 1
        if hits.any():
            return f"race path: segment {int(np.argmax(hits))} collides"
    passed = gates_passed(waypoints, track)
    if passed != list(track.order):
        return f"race path passes gates {passed}, not the order {list(track.order)}"
    return ""


def plan_to_dict(plan: RacePlan) -> dict:
    """The `gateplan plan` JSON: issue 3's keys, plus solved, params, budget and gate segments."""
    legs = []
    trivial = plan.trivial or (False,) * len(plan.legs)
    for leg, res, flat in zip(plan.legs, plan.results, trivial, strict=True):
        legs.append(
            {
                "from": leg.from_label,
                "to": leg.to_label,
                "solved": bool(res.solved),
                "length": finite(res.length),
                "time_s": finite(res.time_s),
                "first_solution_s": finite(res.first_solution_s),
                "iterations": int(res.iterations),
                "collision_checks": int(res.collision_checks),
                "waypoints": np.asarray(res.waypoints, dtype=float).tolist(),
                "start": np.asarray(leg.start, dtype=float).tolist(),
                "goal": np.asarray(leg.goal, dtype=float).tolist(),
                "nodes": int(res.nodes),
                "failure": res.failure,
                "trivial": bool(flat),
            }
        )
    return {
        "track": plan.track.name,
        "planner": plan.planner,
        "seed": int(plan.seed),
        "waypoints": np.asarray(plan.waypoints, dtype=float).tolist(),
        "length": finite(plan.length),
        "legs": legs,
        "solved": bool(plan.solved),
        "failure": plan.failure,
        "params": dict(plan.params),
        "budget": {"iterations": plan.budget.iterations, "time_limit": plan.budget.time_limit},
        "dims": plan.dims,
        "order": list(plan.track.order),
        "gate_segments": [list(s) for s in plan.gate_segments],
        "warmup_s": float(plan.warmup_s),
    }
