"""One-time costs paid before a planner's clock starts: a throw-away leg per planner and process.

The first leg a process plans pays for loading our compiled code from numba's cache (20-40 ms),
OMPL's first space and set-up (~5 ms) and every first call's dispatch, against 0.1-1 ms of real
planning: timed inside leg 0, a sweep's fresh process per run made every planner look slower
than it is, and the fast ones most. `warm_up` plans one short leg of the race on its own world
(the race's first leg whose straight line is blocked, so the planner's whole loop runs), with a
seed of its own and a small iteration budget, and drops the result. It runs once per process
for each (planner, dims, parameters); later calls cost a set lookup. What it cost is returned,
so callers record it apart (`warmup_s`), never inside a leg's time.

The leg is the race's own (not a synthetic one) so that whatever the world builds lazily on its
first query is built here too; its collision checks are taken back off the world's counter.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from collision.track import DEFAULT_DIMS
from planners.problem import Budget, Leg, LegProblem

WARMUP_ITERATIONS = 200  # enough for every planner to take its loop's every branch once
WARMUP_SEED = 7919  # the throw-away leg's own seed: no bearing on the race's legs
_WARM: set[tuple[str, int, str]] = set()


def _key(name: str, dims: int, params: Mapping[str, Any]) -> tuple[str, int, str]:
    return name, int(dims), json.dumps(dict(params), sort_keys=True, default=str)


def is_warm(name: str, dims: int, params: Mapping[str, Any]) -> bool:
    """Whether this process has already planned a throw-away leg with these settings."""
    return _key(name, dims, params) in _WARM


def forget() -> None:
    """Forget which planners this process has warmed: its next plans warm up again (a sweep's
    forkserver warms the shared code once, then lets every forked run warm up on its own)."""
    _WARM.clear()


def straight_free(leg: Leg, world, dims: int = DEFAULT_DIMS, altitude: float | None = None) -> bool:
    """A leg is *trivial* when its straight segment (at the leg's altitude in 2D) is free:
    every planner then returns that segment. The check is not counted as the planner's."""
    p0 = np.asarray(leg.start, dtype=float).copy()
    p1 = np.asarray(leg.goal, dtype=float).copy()
    if dims == 2 and altitude is not None:
        p0[2] = p1[2] = float(altitude)
    before = world.segment_checks
    try:
        return not world.segment_collides(p0, p1)
    finally:
        world.segment_checks = before


def warm_up(
    spec,
    params: Mapping[str, Any],
    problems: Sequence[LegProblem],
    trivial: Sequence[bool] = (),
) -> float:
    """Plan a throw-away leg with `spec` unless this process already did; returns the seconds
    it took (0.0 when already warm). `problems` are the race's legs, `trivial` their flags."""
    if not problems:
        return 0.0
    first = problems[0]
    key = _key(spec.name, first.dims, params)
    if key in _WARM:
        return 0.0
    t0 = time.perf_counter()
    pick = next((p for p, t in zip(problems, trivial, strict=False) if not t), first)
    budget = Budget(iterations=WARMUP_ITERATIONS)
    throwaway = LegProblem(pick.leg, pick.world, budget, WARMUP_SEED, pick.dims, pick.altitude)
    checks = pick.world.segment_checks
    try:
        spec.solve(throwaway, params)
    finally:
        pick.world.segment_checks = checks
    _WARM.add(key)
    return time.perf_counter() - t0
