"""`biased-rrtstar`: the seed's goal-biased RRT*, in 3D (or 2D at a fixed altitude), made fast.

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

It runs until the budget ends (anytime) and returns the best path, or stops early once the best
path is the straight line (nothing can be shorter). With `goal_first` (default) the first sample
is the goal, so a free straight segment is found in the first iteration.

Speed: the nearest-node edge is one scalar check (`World.segment_collides`); candidate parents and
rewires are filtered by cost first (only edges that could lower a cost are worth checking), and
the rest go to the analytic checker's batch path (`World.segments_collide`) in one call, whose
small-batch route culls them against the parts' bounding boxes. Neighbours come from
`planners.nearest.NearIndex` (one distance pass over few nodes, reused when the sample needs no
steering; KD-tree plus a short buffer beyond), samples from a `numpy.random.Generator(seed)` drawn
in blocks ahead of time. Per-node costs and parents, and the near set's bookkeeping, are Python
lists: the loop touches single entries, where NumPy's per-call cost would dominate (measured on
forest.toml: ~230 -> ~160 us per iteration, the batch call ~40 % of it).
An *iteration* is one sample, whatever becomes of it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from collision.world import World
from planners.nearest import NearIndex
from planners.problem import LegProblem, LegResult, path_length, unsolved

DESCRIPTION = "ours: the seed's goal-biased RRT* (k-nearest, batch-checked rewires), anytime"

DEFAULTS: Mapping[str, Any] = {
    "range": 0.5,  # metres: the longest edge a uniform sample is steered to
    "goal_bias": 0.1,  # probability a sample is the goal itself
    "rewire_factor": 1.1,  # k_rrg = rewire_factor * e * (1 + 1/d)
    "informed": False,  # sample the informed ellipse once a solution exists
    "simplify": False,  # shortcut the returned path (off in benchmarks)
    "stop_at_straight": True,  # stop once the best path is the straight start-goal segment
    "goal_first": True,  # the first sample is the goal: try the straight segment at once
    "delay_rewire": False,  # no rewiring until a first solution exists (BIT*'s option)
    "batch_min": 0,  # candidate sets smaller than this use the scalar path (0 = always batch)
}

_BLOCK = 256  # samples drawn ahead of time
_EPS = 1e-12


class _Sampler:
    """Blocks of samples: a goal flag and a point per iteration, from one Generator."""

    def __init__(self, rng: np.random.Generator, lo: np.ndarray, hi: np.ndarray, dims: int,
                 altitude: float | None, goal_bias: float) -> None:
        self.rng, self.lo, self.hi, self.dims = rng, lo, hi, dims
        self.altitude = altitude
        self.goal_bias = goal_bias
        self.ellipse: tuple | None = None  # (centre, rotation, radii) in `dims` coordinates

    def set_informed(self, start: np.ndarray, goal: np.ndarray, c_best: float) -> None:
        d = self.dims
        s, g = start[:d], goal[:d]
        c_min = float(np.linalg.norm(g - s))
        if not math.isfinite(c_best) or c_min <= 0.0 or c_best <= c_min:
            self.ellipse = None
            return
        a1 = (g - s) / c_min
        # an orthonormal basis whose first axis is a1 (Householder reflection of e1)
        e1 = np.zeros(d)
        e1[0] = 1.0
        v = a1 - e1
        rot = np.eye(d) if np.linalg.norm(v) < 1e-12 else (
            np.eye(d) - 2.0 * np.outer(v, v) / float(v @ v))
        r_other = math.sqrt(max(c_best**2 - c_min**2, 0.0)) / 2.0
        radii = np.array([c_best / 2.0] + [r_other] * (d - 1))
        self.ellipse = ((s + g) / 2.0, rot, radii)

    def block(self) -> tuple[np.ndarray, np.ndarray]:
        d, rng = self.dims, self.rng
        goal = rng.random(_BLOCK) < self.goal_bias
        pts = rng.uniform(self.lo[:d], self.hi[:d], size=(_BLOCK, d))
        if self.ellipse is not None:
            centre, rot, radii = self.ellipse
            m = 2 * _BLOCK
            u = rng.standard_normal((m, d))
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            u *= rng.random((m, 1)) ** (1.0 / d)
            cand = centre + (u * radii) @ rot.T
            inside = np.all((cand >= self.lo[:d]) & (cand <= self.hi[:d]), axis=1)
            cand = cand[inside][:_BLOCK]
            pts[: len(cand)] = cand  # any shortfall stays uniform
        if d == 2:
            pts = np.column_stack([pts, np.full(_BLOCK, self.altitude)])
        return goal, pts


class _Checker:
    """Edge checks: the scalar path for the nearest-node edge, the batch path for many edges."""

    def __init__(self, world: World, batch_min: int = 0) -> None:
        self.world = world
        self.batch_min = batch_min

    def one(self, a: np.ndarray, b: np.ndarray) -> bool:
        return self.world.segment_collides(a, b)

    def many(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(m,) bool collides for segments a[i] -> b: one batch call (its small-batch route culls
        by bounding box first), or scalar calls below `batch_min` segments."""
        if len(a) < self.batch_min:
            one = self.world.segment_collides
            return np.array([one(p, b) for p in a], dtype=bool)
        return self.world.segments_collide(a, np.repeat(b[None, :], len(a), axis=0))


def solve(problem: LegProblem, params: Mapping[str, Any]) -> LegResult:
    """Plan one leg; see the module docstring."""
    prm = {**DEFAULTS, **params}
    t0 = time.perf_counter()
    world = problem.world
    checks0 = world.segment_checks
    d = problem.dims
    start = np.asarray(problem.leg.start, dtype=float).copy()
    goal = np.asarray(problem.leg.goal, dtype=float).copy()
    if d == 2:
        start[2] = goal[2] = float(problem.altitude)
    max_it = problem.budget.iterations if problem.budget.iterations is not None else math.inf
    deadline = t0 + problem.budget.time_limit if problem.budget.time_limit else math.inf
    for label, p in (("start", start), ("goal", goal)):
        if world.point_collides(p):
            return unsolved(time.perf_counter() - t0, 0, world.segment_checks - checks0, 0,
                            f"{label} {np.round(p, 3).tolist()} is in collision")

    rng = np.random.default_rng(problem.seed)
    sampler = _Sampler(rng, world.arena_low, world.arena_high, d, problem.altitude,
                       float(prm["goal_bias"]))
    informed = bool(prm["informed"])
    delay_rewire = bool(prm["delay_rewire"])
    check = _Checker(world, int(prm["batch_min"]))
    step = float(prm["range"])
    k_rrg = float(prm["rewire_factor"]) * math.e * (1.0 + 1.0 / d)
    c_min = float(np.linalg.norm(goal - start))

    index = NearIndex(3)  # index.pts is the node table
    # per-node tables as Python lists: the loop reads and writes single entries, where a list
    # is ~10x cheaper than a NumPy array (same float arithmetic, so the same costs)
    parent: list[int] = [-1]
    cost: list[float] = [0.0]
    children: list[list[int]] = [[]]
    index.add(start)

    goal_parent = -1
    goal_dist = math.inf
    best = math.inf
    first_solution = math.nan
    progress: list[tuple[float, int, float]] = []
    it = 0
    flags, samples = sampler.block()
    b = 0

    def reparent(v: int, new_parent: int, new_cost: float) -> None:
        children[parent[v]].remove(v)
        children[new_parent].append(v)
        parent[v] = new_parent
        delta = new_cost - cost[v]
        stack = [v]
        while stack:
            w = stack.pop()
            cost[w] += delta
            stack.extend(children[w])

    while it < max_it:
        if time.perf_counter() >= deadline:
            break
        if b == _BLOCK:
            if informed and math.isfinite(best):
                sampler.set_informed(start, goal, best)
            flags, samples = sampler.block()
            b = 0
        is_goal = bool(flags[b]) or (it == 0 and bool(prm["goal_first"]))
        x = samples[b]
        b += 1
        it += 1
        n = index.n
        k = min(n, int(math.ceil(k_rrg * math.log(n + 1))))
        pts = index.pts
        if is_goal:
            new = goal
            idx, dist = index.knn(goal, k)
            if goal_parent >= 0:
                # the goal is in the tree: re-choose its parent among its near nodes
                idx_l, dist_l = idx.tolist(), dist.tolist()
                c_via = [cost[i] + dd for i, dd in zip(idx_l, dist_l, strict=True)]
                sel = [m for m, c in enumerate(c_via) if c < best - _EPS]
                if sel:
                    hits = check.many(pts[idx[sel]], goal).tolist()
                    free = [m for m, h in zip(sel, hits, strict=True) if not h]
                    if free:
                        j = min(free, key=c_via.__getitem__)  # the first of equal costs
                        goal_parent, goal_dist = idx_l[j], dist_l[j]
                        best = cost[goal_parent] + goal_dist
                        progress.append((time.perf_counter() - t0, it, best))
                if prm["stop_at_straight"] and best <= c_min * (1 + 1e-9):
                    break
                continue
        else:
            i0, d0, dists = index.nearest(x)
            if d0 > step:
                new = pts[i0] + (x - pts[i0]) * (step / d0)
                idx, dist = index.knn(new, k)
            else:
                new = x.copy()
                idx, dist = index.knn(x, k, dists)
        idx_l, dist_l = idx.tolist(), dist.tolist()
        if not is_goal and dist_l[0] < 1e-9:
            continue
        near0 = idx_l[0]
        nearest_free = not check.one(pts[near0].tolist(), new.tolist())
        if not nearest_free and not is_goal:
            continue
        kk = len(idx_l)
        c_node = [cost[i] for i in idx_l]
        c_via = [c + dd for c, dd in zip(c_node, dist_l, strict=True)]
        c_first = c_via[0] if nearest_free else math.inf
        # candidate parents: near nodes (not the nearest, checked above) that beat it
        par = [m for m in range(1, kk) if c_via[m] < c_first - _EPS]
        c_low = min(c_first, min((c_via[m] for m in par), default=math.inf))
        if not math.isfinite(c_low):
            continue
        if is_goal or (delay_rewire and goal_parent < 0):
            rew_cand: list[int] = []
        else:  # rewire candidates: near nodes the new node could reach more cheaply
            rew_cand = [m for m in range(kk) if c_low + dist_l[m] < c_node[m] - _EPS]
        free = [False] * kk
        free[0] = nearest_free
        need = sorted(set(par).union(rew_cand).difference((0,)))
        if need:
            hits = check.many(pts[idx[need]], new).tolist()  # one batch call
            for m, h in zip(need, hits, strict=True):
                free[m] = not h
        j, c_new = 0, (c_via[0] if nearest_free else math.inf)
        for m in par:  # the cheapest free parent, the first of equal costs
            if free[m] and c_via[m] < c_new:
                j, c_new = m, c_via[m]
        if not math.isfinite(c_new):
            continue
        if is_goal:
            goal_parent, goal_dist = idx_l[j], dist_l[j]
        else:
            node = index.add(new)
            parent.append(idx_l[j])
            cost.append(c_new)
            children.append([])
            children[idx_l[j]].append(node)
            rew = [m for m in rew_cand
                   if m != j and free[m] and c_new + dist_l[m] < c_node[m] - _EPS]
            for m in rew:
                c_r = c_new + dist_l[m]
                v = idx_l[m]
                if c_r < cost[v] - _EPS:  # an earlier rewire may have lowered it already
                    reparent(v, node, c_r)
        if goal_parent >= 0:
            c_goal = cost[goal_parent] + goal_dist
            if c_goal < best - _EPS:
                now = time.perf_counter() - t0
                if not math.isfinite(best):
                    first_solution = now
                best = c_goal
                progress.append((now, it, best))
                if informed:
                    sampler.set_informed(start, goal, best)
            if prm["stop_at_straight"] and best <= c_min * (1 + 1e-9):
                break

    elapsed = time.perf_counter() - t0
    pts = index.pts[: index.n]
    n = index.n
    edges = (np.stack([pts[np.array(parent[1:n], dtype=np.intp)], pts[1:n]], axis=1) if n > 1
             else np.zeros((0, 2, 3)))
    if goal_parent >= 0:
        edges = np.concatenate([edges, [[pts[goal_parent], goal]]], axis=0)
    checks = world.segment_checks - checks0
    if goal_parent < 0:
        return unsolved(elapsed, it, checks, n, "no path found within the budget",
                        tuple(progress), edges)
    chain = [goal_parent]
    while parent[chain[-1]] >= 0:
        chain.append(parent[chain[-1]])
    way = np.vstack([pts[chain[::-1]], goal[None, :]])
    if prm["simplify"]:
        way = shortcut(way, world)
        checks = world.segment_checks - checks0
    length = path_length(way)
    if not progress or abs(progress[-1][2] - length) > 1e-9:
        progress.append((elapsed, it, length))
    return LegResult(way, True, length, elapsed, first_solution, it, checks, n, tuple(progress),
                     edges)


def shortcut(way: np.ndarray, world: World) -> np.ndarray:
    """Greedy shortcutting: from each kept point jump to the farthest point it sees (batch)."""
    out = [0]
    i = 0
    last = len(way) - 1
    while i < last:
        later = way[i + 1 :]
        hits = world.segments_collide(np.broadcast_to(way[i], later.shape), later)
        free = np.nonzero(~hits)[0]
        j = i + 1 + int(free.max()) if len(free) else i + 1
        out.append(j)
        i = j
    return way[out]
