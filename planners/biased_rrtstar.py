"""`biased-rrtstar`: the seed's goal-biased RRT*, in 3D (or 2D at a fixed altitude), compiled.

One iteration handles one sample. With probability `goal_bias` the sample is the goal itself:
the goal is connected straight (no steering) to its nearest tree node, kept only if that edge
is collision-free; the goal's other near nodes are tried too (RRT* choose-parent), and once the
goal is in the tree every later goal sample re-chooses its parent among its near nodes. Otherwise
the sample is uniform over the arena (or, with `informed = true` once a solution exists, uniform
over the prolate hyperspheroid of points that could shorten it, Gammell et al. 2014), steered to
at most `range` from its nearest node, and added when that edge is free, with RRT*'s
choose-parent and rewire over its k nearest nodes (Karaman & Frazzoli 2011, k-nearest RRT*):

    k(n) = ceil(k_rrg * log(n + 1)),   k_rrg = rewire_factor * e * (1 + 1/d)

e(1 + 1/d) is the smallest constant for which Karaman & Frazzoli prove asymptotic optimality of
k-nearest RRT* in d dimensions, independent of the free space's volume (unlike the radius
version's gamma, which needs the measure of free space); the 10 % margin (`rewire_factor` 1.1)
is OMPL's default, so both RRT*s rewire over the same number of neighbours.

Budgets. Under an iteration budget or a time limit it runs until the budget ends (anytime) and
returns the best path, or stops early once the best path is the straight line (nothing can be
shorter). With `goal_first` (default) the first sample is the goal, so a free straight segment
is found in the first iteration. With neither (`Budget()`, the CLI without --iterations or
--time-limit) it stops when more work will not pay, the *convergence rule*: from the first
solution on, every `converge_every` iterations in which the tree's best path changed, that path
is shortened lightly (`planners.shortcut`, a few dozen partial shortcuts, ~10 us); the leg ends
once `converge_patience` iterations have passed without that length falling by more than
`converge_tol` (a fraction), or at `converge_cap` iterations. It returns the best path
shortened fully (as `simplify` does), or the shortest light result if that is shorter: the
rule judges the path it returns, and the shortening, not more samples, is what takes an RRT*
path to the locally shortest one in milliseconds. Informed sampling is on in this mode
(`converge_informed`): once the path's corridor is known, only samples that could shorten it
matter. Iterations, not the clock, decide, so the rule is reproducible. Defaults (20, 100,
0.5 %) were chosen on forest: within 0.5 % of the best length BIT* and Informed RRT* reach in
3 s per leg, in a few milliseconds per race (`python -m experiments.perf.planners --targets`).

The whole loop is compiled (`planners.rrtstar_core`, numba nopython, cached), with collision
checks by the analytic kernel (`collision.kernel`) and k-nearest by one pass over the node table
(`planners.nearest`); `NUMBA_DISABLE_JIT=1` runs the same code as plain Python, with the same
waypoints. An *iteration* is one sample, whatever becomes of it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from planners.problem import LegProblem, LegResult, path_length, unsolved
from planners.rrtstar_core import (
    STATUS_OK,
    STATUS_START_HIT,
    LegInput,
    LegParams,
    plan_leg,
    tree_path,
)
from planners.shortcut import ATTEMPTS, JUDGE_ATTEMPTS, JUDGE_PATIENCE, PATIENCE, shorten

DESCRIPTION = (
    "ours: the seed's goal-biased RRT* (k-nearest), compiled, anytime; with no budget "
    "it stops when converged and returns the shortened path"
)

DEFAULTS: Mapping[str, Any] = {
    "range": 0.5,  # metres: the longest edge a uniform sample is steered to
    "goal_bias": 0.1,  # probability a sample is the goal itself
    "rewire_factor": 1.1,  # k_rrg = rewire_factor * e * (1 + 1/d)
    "informed": False,  # sample the informed ellipse once a solution exists
    "simplify": False,  # shortcut the returned path (off in benchmarks)
    "stop_at_straight": True,  # stop once the best path is the straight start-goal segment
    "goal_first": True,  # the first sample is the goal: try the straight segment at once
    "delay_rewire": False,  # no rewiring until a first solution exists (BIT*'s option)
    # the convergence rule, used only when the budget has neither iterations nor a time limit
    "converge_every": 20,  # iterations between shortenings of the best path
    "converge_patience": 100,  # stop after this many iterations without a gain ...
    "converge_tol": 0.005,  # ... of more than this fraction of the shortened length
    "converge_cap": 20000,  # and never run more iterations than this
    "converge_informed": True,  # sample the informed set once solved (as `informed`)
}

_NO_LIMIT = 2**62  # iterations: "until the time limit"


def solve(problem: LegProblem, params: Mapping[str, Any]) -> LegResult:
    """Plan one leg; see the module docstring."""
    prm = {**DEFAULTS, **params}
    t0 = time.perf_counter()
    world = problem.world
    d = problem.dims
    start = np.array(problem.leg.start, dtype=np.float64)
    goal = np.array(problem.leg.goal, dtype=np.float64)
    altitude = float(problem.altitude) if d == 2 else math.nan
    if d == 2:
        start[2] = goal[2] = altitude
    budget = problem.budget
    converge = budget.unbudgeted
    if budget.iterations is not None:
        max_it = int(budget.iterations)
    else:
        max_it = int(prm["converge_cap"]) if converge else _NO_LIMIT
    time_limit = float(budget.time_limit) if budget.time_limit is not None else math.inf
    k_rrg = float(prm["rewire_factor"]) * math.e * (1.0 + 1.0 / d)
    seed = int(problem.seed) % 2**32
    informed = bool(prm["informed"]) or (converge and bool(prm["converge_informed"]))
    leg = LegInput(
        start,
        goal,
        world.arena_low.astype(np.float64),
        world.arena_high.astype(np.float64),
        d,
        altitude,
    )
    core = LegParams(
        seed=seed,
        max_it=max_it,
        t_origin=t0,
        time_limit=time_limit,
        goal_bias=float(prm["goal_bias"]),
        step=float(prm["range"]),
        k_rrg=k_rrg,
        informed=informed,
        goal_first=bool(prm["goal_first"]),
        delay_rewire=bool(prm["delay_rewire"]),
        stop_at_straight=bool(prm["stop_at_straight"]),
        converge=converge,
        conv_every=int(prm["converge_every"]),
        conv_patience=int(prm["converge_patience"]),
        conv_tol=float(prm["converge_tol"]),
        judge_attempts=JUDGE_ATTEMPTS,
        judge_patience=JUDGE_PATIENCE,
        sc_attempts=ATTEMPTS,
        sc_patience=PATIENCE,
    )
    out = plan_leg(leg, world.geometry, core)
    pts, parent, n, goal_parent, checks = out.pts, out.parent, out.n, out.goal_parent, out.checks
    world.segment_checks += int(checks)
    if out.status != STATUS_OK:
        label, p = ("start", start) if out.status == STATUS_START_HIT else ("goal", goal)
        return unsolved(
            time.perf_counter() - t0,
            0,
            int(checks),
            0,
            f"{label} {np.round(p, 3).tolist()} is in collision",
        )
    prog = out.progress
    order = np.lexsort((prog[:, 0], prog[:, 1]))  # improvements and schedule, by iteration
    progress = tuple((float(t), int(i), float(c)) for t, i, c in prog[order])
    edges = np.stack([pts[parent[1:]], pts[1:]], axis=1) if n > 1 else np.zeros((0, 2, 3))
    if goal_parent >= 0:
        edges = np.concatenate([edges, [[pts[goal_parent], goal]]], axis=0)
    if goal_parent < 0:
        return unsolved(
            time.perf_counter() - t0,
            int(out.iterations),
            int(checks),
            int(n),
            "no path found within the budget",
            progress,
            edges,
        )
    if converge and len(out.short):
        way = out.short
    else:
        way = tree_path(pts, parent, goal_parent, goal)
        if prm["simplify"]:
            c0 = world.segment_checks
            way = shorten(way, world, seed)
            checks += world.segment_checks - c0
    elapsed = time.perf_counter() - t0
    length = path_length(way)
    if not progress or abs(progress[-1][2] - length) > 1e-9:
        progress += ((elapsed, int(out.iterations), length),)
    return LegResult(
        way,
        True,
        length,
        elapsed,
        float(out.first_s),
        int(out.iterations),
        int(checks),
        int(n),
        progress,
        edges,
    )
