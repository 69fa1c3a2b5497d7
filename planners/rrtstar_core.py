"""The compiled loop of `biased-rrtstar` (see `planners.biased_rrtstar` for the algorithm).

One call plans one leg: sampling, k-nearest, steering, choose-parent, rewire, the goal's direct
connection, informed sampling, the straight-line stop, the convergence rule and the cost record,
all in one nopython function calling the analytic kernel directly. The generator is NumPy's
legacy Mersenne Twister as numba implements it, seeded inside the call, so a seed and an
iteration budget give the same tree in every process, compiled or (NUMBA_DISABLE_JIT=1) not.
The clock (`planners.clock`) is read every 16 iterations under a time limit, when the best
cost improves, and at each row of the fixed progress schedule (`_schedule`: 64-127 rows evenly
spaced in iterations, whatever the run's length, so a cost curve can be drawn from any run).

Choose-parent checks the candidate parents cheapest first and stops at the first free one
(the cheapest free parent, as checking all and taking the minimum would give); rewire checks a
near node only when the new node would lower its cost, and reuses any answer choose-parent
already has for the same edge (always checked from the near node to the new one).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from collision.compiled import compiled
from collision.kernel import point_hits, segment_hits
from planners.clock import monotonic
from planners.nearest import BRUTE_N, grid_add, grid_fill, grid_for, grid_knn
from planners.shortcut import shorten_compiled

EPS = 1e-12
_UNKNOWN, _FREE, _HIT = 0, 1, 2
STATUS_OK, STATUS_START_HIT, STATUS_GOAL_HIT = 0, 1, 2


# Element loops instead of slice assignment throughout the compiled code: numba lowers every
# array-to-array slice assignment with a shape-mismatch error path whose compilation costs ~2 s
# of CPU each on a cold cache (26 s of the first plan's 30 s before this).
@compiled(python=False)
def _grow(a: np.ndarray, size: int) -> np.ndarray:
    """1-D `a` in a longer array of `size` elements."""
    out = np.empty(size, a.dtype)
    for i in range(a.shape[0]):
        out[i] = a[i]
    return out


@compiled(python=False)
def _grow_rows(a: np.ndarray, size: int) -> np.ndarray:
    """(n, 3) `a` in a longer array of `size` rows (one function per rank: a generic one
    reshapes, whose error paths cost ~0.2 s more to compile)."""
    out = np.empty((size, 3), np.float64)
    for i in range(a.shape[0]):
        for c in range(3):
            out[i, c] = a[i, c]
    return out


@compiled(python=False)
def _near_buffers(k_rrg: float, cap: int):
    """Scratch for a near set of up to k(cap) nodes: idx, dist, c_node, c_via, status, order."""
    kb = math.ceil(k_rrg * math.log(cap + 1.0)) + 2
    return (
        np.empty(kb, np.int64),
        np.empty(kb, np.float64),
        np.empty(kb, np.float64),
        np.empty(kb, np.float64),
        np.empty(kb, np.int64),
        np.empty(kb, np.int64),
    )


@compiled(python=False)
def _ellipse(
    start: np.ndarray,
    goal: np.ndarray,
    dims: int,
    c_best: float,
    rot: np.ndarray,
    radii: np.ndarray,
) -> bool:
    """The informed set of paths shorter than c_best: rotation (rows: world axes) and radii of
    the prolate hyperspheroid with foci start, goal; False when it is empty or degenerate."""
    c_min = 0.0
    for c in range(dims):
        c_min += (goal[c] - start[c]) ** 2
    c_min = math.sqrt(c_min)
    if not (c_best < math.inf) or c_min <= 0.0 or c_best <= c_min:
        return False
    # Householder reflection taking e1 to a1 = (goal - start) / c_min
    v = np.empty(dims, np.float64)
    vv = 0.0
    for c in range(dims):
        v[c] = (goal[c] - start[c]) / c_min - (1.0 if c == 0 else 0.0)
        vv += v[c] * v[c]
    for r in range(dims):
        for c in range(dims):
            rot[r, c] = (1.0 if r == c else 0.0) - (2.0 * v[r] * v[c] / vv if vv > 1e-24 else 0.0)
    radii[0] = c_best / 2.0
    r2 = c_best * c_best - c_min * c_min
    r_other = math.sqrt(r2 if r2 > 0.0 else 0.0) / 2.0
    for c in range(1, dims):
        radii[c] = r_other
    return True


@compiled(python=False)
def _sample(
    lo: np.ndarray,
    hi: np.ndarray,
    dims: int,
    altitude: float,
    informed: bool,
    centre: np.ndarray,
    rot: np.ndarray,
    radii: np.ndarray,
    out: np.ndarray,
) -> None:
    """A sample into out: uniform over the arena, or over the informed set inside the arena
    (rejection: 64 tries, then uniform)."""
    if informed:
        u = np.empty(dims, np.float64)
        for _ in range(64):
            while True:  # uniform in the unit ball: rejection from the cube
                s = 0.0
                for c in range(dims):
                    u[c] = 2.0 * np.random.random() - 1.0
                    s += u[c] * u[c]
                if s <= 1.0:
                    break
            inside = True
            for r in range(dims):
                x = centre[r]
                for c in range(dims):
                    x += rot[r, c] * u[c] * radii[c]
                out[r] = x
                if not (lo[r] <= x <= hi[r]):
                    inside = False
            if inside:
                if dims == 2:
                    out[2] = altitude
                return
    for c in range(dims):
        out[c] = lo[c] + (hi[c] - lo[c]) * np.random.random()
    if dims == 2:
        out[2] = altitude


@compiled(python=False)
def _length(way: np.ndarray) -> float:
    length = 0.0
    for i in range(way.shape[0] - 1):
        length += math.sqrt(
            (way[i + 1, 0] - way[i, 0]) ** 2
            + (way[i + 1, 1] - way[i, 1]) ** 2
            + (way[i + 1, 2] - way[i, 2]) ** 2
        )
    return length


@compiled
def tree_path(
    pts: np.ndarray, parent: np.ndarray, goal_parent: int, goal: np.ndarray
) -> np.ndarray:
    """(K, 3) waypoints root .. goal_parent, goal."""
    m = 1
    v = goal_parent
    while v >= 0:
        m += 1
        v = parent[v]
    way = np.empty((m, 3), np.float64)
    for c in range(3):
        way[m - 1, c] = goal[c]
    v = goal_parent
    i = m - 2
    while v >= 0:
        for c in range(3):
            way[i, c] = pts[v, c]
        i -= 1
        v = parent[v]
    return way


@compiled(python=False)
def _cheapest_first(c_via: np.ndarray, j0: int, m: int, bound: float, order: np.ndarray) -> int:
    """order[:nc] = the j in j0..m-1 with c_via[j] < bound, by c_via (stable); returns nc."""
    nc = 0
    for j in range(j0, m):
        if c_via[j] < bound:
            q = nc
            while q > 0 and c_via[order[q - 1]] > c_via[j]:
                order[q] = order[q - 1]
                q -= 1
            order[q] = j
            nc += 1
    return nc


@compiled(python=False)
def _reparent(
    v: int,
    new_parent: int,
    new_cost: float,
    parent: np.ndarray,
    cost: np.ndarray,
    first: np.ndarray,
    nxt: np.ndarray,
    prv: np.ndarray,
    stack: np.ndarray,
) -> None:
    """Move v under new_parent at cost new_cost; its subtree's costs follow."""
    p = parent[v]
    if prv[v] >= 0:
        nxt[prv[v]] = nxt[v]
    else:
        first[p] = nxt[v]
    if nxt[v] >= 0:
        prv[nxt[v]] = prv[v]
    prv[v] = -1
    nxt[v] = first[new_parent]
    if first[new_parent] >= 0:
        prv[first[new_parent]] = v
    first[new_parent] = v
    parent[v] = new_parent
    delta = new_cost - cost[v]
    top = 0
    stack[0] = v
    top = 1
    while top > 0:
        top -= 1
        w = stack[top]
        cost[w] += delta
        c = first[w]
        while c >= 0:
            stack[top] = c
            top += 1
            c = nxt[c]


SCHEDULE_ROWS = 64  # a run of n >= 64 iterations keeps 64..127 scheduled progress rows


@compiled(python=False)
def _schedule(
    sched: np.ndarray, n_sched: int, stride: int, t: float, it: int, best: float, limit: int
):
    """Record (t, it, best) in the fixed schedule: every `stride` iterations, `stride` doubling
    (and every other row dropped) whenever `limit` (2 * SCHEDULE_ROWS) rows are held, so any run
    keeps between SCHEDULE_ROWS and twice that, evenly spaced in iterations. Returns (n, stride)."""
    sched[n_sched, 0] = t
    sched[n_sched, 1] = it
    sched[n_sched, 2] = best
    n_sched += 1
    if n_sched == limit:
        w = 0
        for r in range(n_sched):
            if int(sched[r, 1]) % (2 * stride) == 0:
                for c in range(3):
                    sched[w, c] = sched[r, c]
                w += 1
        n_sched = w
        stride *= 2
    return n_sched, stride


class LegInput(NamedTuple):
    """One leg as the compiled loop sees it: its ends, the arena, the planning space."""

    start: np.ndarray  # (3,) float64
    goal: np.ndarray  # (3,) float64
    lo: np.ndarray  # (3,) arena low corner
    hi: np.ndarray  # (3,) arena high corner
    dims: int  # 3, or 2 at `altitude`
    altitude: float  # nan in 3D


class LegParams(NamedTuple):
    """The loop's settings, resolved (see `planners.biased_rrtstar` for what each means).

    Times are seconds since `t_origin` (a perf_counter value); `time_limit` may be inf and
    `max_it` very large. With `converge`, every `conv_every` iterations after the first
    solution (when the best cost moved) the best path is shortened lightly (`judge_attempts`
    partial shortcuts); the run stops once `conv_patience` iterations passed without that
    length falling by more than the fraction `conv_tol`, and returns the shorter of the best
    path shortened fully (`sc_attempts`) and the shortest light result seen."""

    seed: int
    max_it: int
    t_origin: float
    time_limit: float
    goal_bias: float
    step: float
    k_rrg: float
    informed: bool
    goal_first: bool
    delay_rewire: bool
    stop_at_straight: bool
    converge: bool
    conv_every: int
    conv_patience: int
    conv_tol: float
    judge_attempts: int
    judge_patience: int
    sc_attempts: int
    sc_patience: int


class LegOutcome(NamedTuple):
    """What one leg's loop found: the tree (`pts[:n]`, `parent`), the goal's parent
    (-1: unsolved) and edge length, the work done, `progress` (m, 3) of (time, iteration,
    best cost): every improvement, then the fixed schedule's rows (`_schedule`, best cost inf
    before a solution) and the last iteration's, the first solution's time (nan if none) and
    the shortened path ((0, 3) unless `converge` found one)."""

    status: int  # STATUS_OK, or the end found in collision
    pts: np.ndarray
    parent: np.ndarray
    n: int
    goal_parent: int
    goal_dist: float
    iterations: int
    checks: int
    progress: np.ndarray
    first_s: float
    short: np.ndarray


@compiled
def plan_leg(leg: LegInput, geo, prm: LegParams) -> LegOutcome:
    """Plan one leg over the kernel geometry `geo` (`collision.World.geometry`)."""
    start, goal, lo, hi, dims, altitude = (
        leg.start,
        leg.goal,
        leg.lo,
        leg.hi,
        leg.dims,
        leg.altitude,
    )
    seed, max_it, t_origin, time_limit = prm.seed, prm.max_it, prm.t_origin, prm.time_limit
    goal_bias, step, k_rrg, informed = prm.goal_bias, prm.step, prm.k_rrg, prm.informed
    goal_first, delay_rewire = prm.goal_first, prm.delay_rewire
    stop_at_straight, converge = prm.stop_at_straight, prm.converge
    conv_every, conv_patience, conv_tol = prm.conv_every, prm.conv_patience, prm.conv_tol
    judge_attempts, judge_patience = prm.judge_attempts, prm.judge_patience
    sc_attempts, sc_patience = prm.sc_attempts, prm.sc_patience
    np.random.seed(seed)
    checks = 0
    empty = np.empty((0, 3), np.float64)
    prog = np.empty((64, 3), np.float64)
    n_prog = 0
    if point_hits(start[0], start[1], start[2], geo):
        return LegOutcome(
            STATUS_START_HIT,
            empty,
            np.empty(0, np.int64),
            0,
            -1,
            math.nan,
            0,
            checks,
            prog[:0],
            math.nan,
            empty,
        )
    if point_hits(goal[0], goal[1], goal[2], geo):
        return LegOutcome(
            STATUS_GOAL_HIT,
            empty,
            np.empty(0, np.int64),
            0,
            -1,
            math.nan,
            0,
            checks,
            prog[:0],
            math.nan,
            empty,
        )
    timed = time_limit < math.inf
    cap = 1024 if max_it > 1023 else max_it + 1
    pts = np.empty((cap, 3), np.float64)
    parent = np.empty(cap, np.int64)
    cost = np.empty(cap, np.float64)
    first = np.empty(cap, np.int64)
    nxt = np.empty(cap, np.int64)
    prv = np.empty(cap, np.int64)
    stack = np.empty(cap, np.int64)
    idx, dist, c_node, c_via, status, order = _near_buffers(k_rrg, cap)
    link = np.empty(cap, np.int64)
    frame, shape = grid_for(lo, hi, 1, dims)  # no grid until the tree outgrows BRUTE_N nodes
    head = np.empty(0, np.int64)
    next_grid = BRUTE_N + 1  # tree size at which the grid is (re)built
    for c in range(3):
        pts[0, c] = start[c]
    parent[0] = -1
    cost[0] = 0.0
    first[0] = -1
    nxt[0] = -1
    prv[0] = -1
    n = 1

    c_min = math.sqrt(
        (goal[0] - start[0]) ** 2 + (goal[1] - start[1]) ** 2 + (goal[2] - start[2]) ** 2
    )
    straight = c_min * (1.0 + 1e-9)
    rot = np.empty((dims, dims), np.float64)
    radii = np.empty(dims, np.float64)
    centre = np.empty(dims, np.float64)
    for c in range(dims):
        centre[c] = (start[c] + goal[c]) / 2.0
        radii[c] = 0.0
        for r in range(dims):
            rot[r, c] = 1.0 if r == c else 0.0
    use_ellipse = False
    x = np.empty(3, np.float64)
    new = np.empty(3, np.float64)

    goal_parent = -1
    goal_dist = math.nan
    best = math.inf
    first_s = math.nan
    short = empty
    short_len = math.inf
    conv_cost = math.inf  # best cost at the last shortening
    conv_check = -1  # iteration of the last shortening
    conv_gain = 0  # iteration of the last shortening that gained more than conv_tol
    sched = np.empty((2 * SCHEDULE_ROWS + 1, 3), np.float64)  # + the last iteration's row
    n_sched = 0
    stride = 1
    it = 0
    while it < max_it:
        if it % stride == 0:
            now = monotonic() - t_origin
            n_sched, stride = _schedule(sched, n_sched, stride, now, it, best, 2 * SCHEDULE_ROWS)
        if stop_at_straight and best <= straight:
            break
        if converge and goal_parent >= 0:
            if conv_check < 0 or it - conv_check >= conv_every:
                if best < conv_cost:  # the tree's path changed: shorten it again
                    conv_cost = best
                    way, c_sc = shorten_compiled(
                        tree_path(pts, parent, goal_parent, goal),
                        geo,
                        seed,
                        judge_attempts,
                        judge_patience,
                    )
                    checks += c_sc
                    length = _length(way)
                    if length < short_len * (1.0 - conv_tol):
                        conv_gain = it
                    if length < short_len:
                        short, short_len = way, length
                conv_check = it
            if it - conv_gain >= conv_patience:
                break
        if timed and (it & 15) == 0 and monotonic() - t_origin >= time_limit:
            break
        is_goal = np.random.random() < goal_bias or (it == 0 and goal_first)
        if not is_goal:
            _sample(lo, hi, dims, altitude, use_ellipse, centre, rot, radii, x)
        it += 1
        if n == cap:  # room for one more node
            cap *= 2
            pts = _grow_rows(pts, cap)
            parent = _grow(parent, cap)
            cost = _grow(cost, cap)
            first = _grow(first, cap)
            nxt = _grow(nxt, cap)
            prv = _grow(prv, cap)
            link = _grow(link, cap)
            stack = np.empty(cap, np.int64)
            idx, dist, c_node, c_via, status, order = _near_buffers(k_rrg, cap)
        k = math.ceil(k_rrg * math.log(n + 1.0))
        if k > n:
            k = n
        if is_goal:
            for c in range(3):
                new[c] = goal[c]
            m = grid_knn(frame, shape, head, link, pts, n, goal[0], goal[1], goal[2], k, idx, dist)
            if goal_parent >= 0:
                # the goal is in the tree: re-choose its parent among its near nodes, cheapest
                # candidate first
                for j in range(m):
                    c_via[j] = cost[idx[j]] + dist[j]
                nc = _cheapest_first(c_via, 0, m, best - EPS, order)
                for q in range(nc):
                    j = order[q]
                    v = idx[j]
                    checks += 1
                    if not segment_hits(
                        pts[v, 0], pts[v, 1], pts[v, 2], goal[0], goal[1], goal[2], geo
                    ):
                        goal_parent, goal_dist = v, dist[j]
                        best = c_via[j]
                        if n_prog == prog.shape[0]:
                            prog = _grow_rows(prog, 2 * n_prog)
                        prog[n_prog, 0] = monotonic() - t_origin
                        prog[n_prog, 1] = it
                        prog[n_prog, 2] = best
                        n_prog += 1
                        if informed:
                            use_ellipse = _ellipse(start, goal, dims, best, rot, radii)
                        break
                continue
        else:
            # the nearest node alone first: a steered sample needs its own near set
            grid_knn(frame, shape, head, link, pts, n, x[0], x[1], x[2], 1, idx, dist)
            d0 = dist[0]
            if d0 > step:
                p = idx[0]
                f = step / d0
                for c in range(3):
                    new[c] = pts[p, c] + (x[c] - pts[p, c]) * f
            else:
                for c in range(3):
                    new[c] = x[c]
            m = grid_knn(frame, shape, head, link, pts, n, new[0], new[1], new[2], k, idx, dist)
            if dist[0] < 1e-9:
                continue
        v0 = idx[0]
        checks += 1
        nearest_free = not segment_hits(
            pts[v0, 0], pts[v0, 1], pts[v0, 2], new[0], new[1], new[2], geo
        )
        if not nearest_free and not is_goal:
            continue
        for j in range(m):
            c_node[j] = cost[idx[j]]
            c_via[j] = c_node[j] + dist[j]
            status[j] = _UNKNOWN
        status[0] = _FREE if nearest_free else _HIT
        c_new = c_via[0] if nearest_free else math.inf
        bj = 0 if nearest_free else -1
        # choose-parent: near nodes that beat the nearest, cheapest first
        nc = _cheapest_first(c_via, 1, m, c_new - EPS, order)
        for q in range(nc):
            j = order[q]
            v = idx[j]
            checks += 1
            if segment_hits(pts[v, 0], pts[v, 1], pts[v, 2], new[0], new[1], new[2], geo):
                status[j] = _HIT
            else:
                status[j] = _FREE
                bj, c_new = j, c_via[j]
                break
        if bj < 0:
            continue
        if is_goal:
            goal_parent, goal_dist = idx[bj], dist[bj]
        else:
            node = n
            pn = idx[bj]
            for c in range(3):
                pts[node, c] = new[c]
            parent[node] = pn
            cost[node] = c_new
            first[node] = -1
            prv[node] = -1
            nxt[node] = first[pn]
            if first[pn] >= 0:
                prv[first[pn]] = node
            first[pn] = node
            n += 1
            if n >= next_grid:
                frame, shape = grid_for(lo, hi, n, dims)
                head = grid_fill(frame, shape, pts, n, link)
                next_grid = 2 * n
            elif n > BRUTE_N:
                grid_add(frame, shape, head, link, pts, node)
            if not (delay_rewire and goal_parent < 0):
                for j in range(m):
                    if j == bj or status[j] == _HIT:
                        continue
                    c_r = c_new + dist[j]
                    v = idx[j]
                    if not (c_r < c_node[j] - EPS and c_r < cost[v] - EPS):
                        continue
                    if status[j] == _UNKNOWN:
                        checks += 1
                        if segment_hits(
                            pts[v, 0], pts[v, 1], pts[v, 2], new[0], new[1], new[2], geo
                        ):
                            continue
                    _reparent(v, node, c_r, parent, cost, first, nxt, prv, stack)
        if goal_parent >= 0:
            c_goal = cost[goal_parent] + goal_dist
            if c_goal < best - EPS:
                now = monotonic() - t_origin
                if not (best < math.inf):
                    first_s = now
                best = c_goal
                if n_prog == prog.shape[0]:
                    prog = _grow_rows(prog, 2 * n_prog)
                prog[n_prog, 0] = now
                prog[n_prog, 1] = it
                prog[n_prog, 2] = best
                n_prog += 1
                if informed:
                    use_ellipse = _ellipse(start, goal, dims, best, rot, radii)
    if converge and goal_parent >= 0:
        way, c_sc = shorten_compiled(
            tree_path(pts, parent, goal_parent, goal), geo, seed, sc_attempts, sc_patience
        )
        checks += c_sc
        if _length(way) < short_len:
            short = way
    if n_sched == 0 or int(sched[n_sched - 1, 1]) != it:  # the run's last iteration, kept
        now = monotonic() - t_origin
        n_sched, stride = _schedule(sched, n_sched, stride, now, it, best, 2 * SCHEDULE_ROWS + 1)
    rows = np.empty((n_prog + n_sched, 3), np.float64)
    for r in range(n_prog):
        for c in range(3):
            rows[r, c] = prog[r, c]
    for r in range(n_sched):
        for c in range(3):
            rows[n_prog + r, c] = sched[r, c]
    return LegOutcome(
        STATUS_OK,
        pts[:n],
        parent[:n],
        n,
        goal_parent,
        goal_dist,
        it,
        checks,
        rows,
        first_s,
        short,
    )
