"""The polish of a verified racing line, kept only where it passes the same checks and
is faster: its stops at added waypoints dropped (`_unstopped`), then its segments
re-timed and moved under the two-phase vector model (`_vector_timed`), with the windows
that pin it slid under it (`_slid`) and its long segments halved (`_halved`)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from collision.world import World
from planners.errors import PlanningError
from planners.motion import racing_fast as rf
from planners.motion.racing_checks import LineChecks, _clean, _verified, _way_down
from planners.motion.racing_point_mass import (
    PointMassLine,
    _limits,
    _problem,
    _Waypoint,
    solve_windows,
)
from planners.motion.racing_sensing import apply_zones
from planners.motion.racing_shaping import _pm_states
from planners.motion.racing_types import RacingOptions
from planners.motion.racing_windows import MAX_WINDOW, room_half, window_frame

UNSTOP_REACH = 3  # waypoints each side of a dropped stop re-solved (5 cost more, gained less)
UNSTOP_MISSES = 2  # the line's stops are left as they are after this many kept in a row
# a segment one end of which a failed try takes back may need longer than either of its times
TAKE_BACK_STRETCH = (1.0, 1.15, 1.35, 1.6)
STOP_SPEED = 0.05  # m/s: an added waypoint the line crosses slower than this is a stop


def _vectored(waypoints, line, poly, shift, limits, o: RacingOptions, geo, checks):
    """(waypoints, line, poly, shift): the verified line under the vector model
    (`_vector_timed`), the line as it was where nothing passes the checks faster."""
    problem = _problem(waypoints, o.tail_weight, geo)
    off = np.array([w.offset for w in waypoints], dtype=float)
    return waypoints, *_vector_timed(line, poly, shift, problem, off, limits, o, checks)


def _halvings(waypoints, line, poly, shift, limits, o: RacingOptions, geo, checks, world, keep):
    """The vector model again with the line's long segments halved (`_halved`), `halvings`
    rounds while it pays: (waypoints, line, poly, shift)."""
    for _ in range(o.halvings):
        split, halved = _halved(waypoints, line, world, keep, o)
        if halved is line:
            break
        problem = _problem(split, o.tail_weight, geo)
        off = _offsets(split, halved.P)  # where the vector pass moved the crossings
        timed = _vector_timed(halved, poly, shift, problem, off, limits, o, checks)
        if timed[0] is halved:  # not kept: slower, or fails a check
            break
        waypoints, (line, poly, shift) = split, timed
    return waypoints, line, poly, shift


def _unstopped(waypoints, line, poly, shift, limits, o: RacingOptions, geo, checks: LineChecks):
    """The verified line without the added waypoints it stops at, where it is faster so: a
    window round a plan's corner (a U-turn round a gate's frame, a reversal past a gate)
    pins the turn's apex on the plan's path, and the search's best there is a full stop
    (measured: 0.15-0.4 s each on low-loop). Each stopped waypoint in turn (`unstops` at
    most, none after UNSTOP_MISSES tries in a row that kept the line) is dropped, its
    neighbours re-solved (`solve_windows`, the segment across kept clear by the search), and
    the line kept if it passes every check, its lap is shorter and the way down from its end
    is no nearer the parts. Deterministic and bounded: one window solve per try."""
    v_max, a_max, tau = limits
    tried: set[int] = set()
    misses = 0  # tries in a row that kept the line: the rest are alike (a track's laps repeat)
    for _ in range(o.unstops):
        if misses >= UNSTOP_MISSES:
            break
        speeds = np.linalg.norm(line.V, axis=1)
        stops = [
            k
            for k, w in enumerate(waypoints)
            if w.kind == rf.KIND_PASS and not w.zone and speeds[k] < STOP_SPEED
            and id(w) not in tried
        ]  # fmt: skip
        if not stops:
            break
        k = stops[0]
        tried.add(id(waypoints[k]))
        trial = [replace(w) for w in waypoints]  # the kept line's waypoints stay as solved
        del trial[k]
        trial[k - 1].check = True
        apply_zones(trial, o.speed_zones)  # the merged segment's cap
        try:
            new = solve_windows(trial, [k - 1, k], v_max, a_max, o, tail_weight=o.tail_weight,
                                geo=geo, reach=UNSTOP_REACH)  # fmt: skip
        except PlanningError:
            misses += 1
            continue
        shaped = _clean(new, tau, checks)
        misses += 1
        if (
            shaped is not None
            and new.gate_times()[-1] + shaped[1] < line.gate_times()[-1] + shift
            and _way_down(new, checks.world) >= min(_way_down(line, checks.world), 0.0)
        ):
            waypoints, line, (poly, shift) = trial, new, shaped
            misses = 0
    return waypoints, line, poly, shift


PIN_EDGE = 0.9  # of a window's half width: a crossing this far out is pinned by its edge


def _pinned(waypoints, line: PointMassLine) -> list[int]:
    """The added windows (a plan's corner, a repair's; not a speed zone's or an opening's) the
    solved line crosses at their edge: where the window, not the parts, holds the line."""
    out = []
    for k, w in enumerate(waypoints):
        if w.kind != rf.KIND_PASS or w.zone or w.opening or w.half <= 0.0:
            continue
        if max(abs(w.offset[0]), abs(w.offset[1])) >= PIN_EDGE * w.half:
            out.append(k)
    return out


SLIDE_WINDOW = 0.2  # m: half-width of a window moved under the line at most
# a line pinned at more windows is not slid: they would be re-solved at once, most of the line
# (measured: forest's 19 cut a tree in every try, for 0.4 s of CPU)
SLIDE_MOST = 8
SLIDE_TRIES = 2  # re-solves of a slide round, the windows near a failure left where they were
SLIDE_REACH = 0.3  # s: the moved windows this near a failure in time stay for the next try


def _slid(waypoints, line, poly, shift, limits, o: RacingOptions, geo, checks, keep: float):
    """The verified line with the windows that pin it moved under it: each window the line
    crosses at its edge (`_pinned`) re-centred on its crossing (its half width as the room
    there allows, SLIDE_WINDOW at most), all at once, the line re-solved round them and kept
    if it passes every check and is faster. Where it fails a check, the moved windows within
    SLIDE_REACH s of the failure stay where they were for the next try (SLIDE_TRIES at most).
    `slides` rounds at most, stopping at the first that does not pay. A window on the plan's
    corner holds the line within 0.1 m of the planner's path, which the fastest line need not
    follow (measured on forest: the optimum passes 0.3-0.7 m from most of them)."""
    v_max, a_max, tau = limits
    for _ in range(o.slides):
        moved = _pinned(waypoints, line)
        if len(moved) > SLIDE_MOST:
            break
        kept = None
        for _try in range(SLIDE_TRIES):
            if not moved:
                break
            trial = [replace(w) for w in waypoints]
            for k in moved:
                w = trial[k]
                point = w.pos + w.offset[0] * w.frame[0] + w.offset[1] * w.frame[2]
                w.pos, w.offset = point, (0.0, 0.0)
                w.half = room_half(point, checks.world, keep, SLIDE_WINDOW)
                w.dirty = True
            apply_zones(trial, o.speed_zones)
            try:
                new = solve_windows(trial, moved, v_max, a_max, o, tail_weight=o.tail_weight,
                                    geo=geo, reach=UNSTOP_REACH)  # fmt: skip
            except PlanningError:
                break
            shaped, where = _verified(new, tau, checks)
            if shaped is not None:
                faster = new.gate_times()[-1] + shaped[1] < line.gate_times()[-1] + shift
                down = _way_down(new, checks.world) >= min(_way_down(line, checks.world), 0.0)
                if faster and down:
                    kept = (trial, new, shaped)
                break
            times = new.times
            near = set()
            for tc in where:  # the moved windows near a failure, else the nearest one
                gap = np.abs(times[moved] - tc)
                near |= {k for k, g in zip(moved, gap, strict=True) if g <= SLIDE_REACH}
                near.add(moved[int(np.argmin(gap))])
            moved = [k for k in moved if k not in near]
        if kept is None:
            break
        waypoints, line, (poly, shift) = kept
    return waypoints, line, poly, shift


def _vector_timed(
    line, poly, shift, wp: rf.Waypoints, off, limits, o: RacingOptions, checks: LineChecks
):
    """The verified line with its segments re-timed by the two-phase vector profile
    (`racing_fast.retime`: the same waypoint states, one acceleration vector per phase
    anywhere in the vehicle's set, not a box per axis), kept if it passes every check of the
    repair loop and its lap is shorter. A changed segment near where the shaped line fails a
    check (within tau / 2 of a cut, a gate it misses, ...: `_verified`) goes back to its box
    profile for the next try (`_taken_back`; `retimes` tries at most). The velocities and
    crossing points are moved under the vector model before the first check
    (`racing_fast.vector_descent`, `descents` sweeps), and once more, round what a failure took
    back, where the take-back spread beyond it (a moved neighbour no profile joins).
    Deterministic: the same line in, the same line out."""
    v_max, a_max, tau = limits
    use = np.ones(len(line.T), dtype=np.bool_)
    lim = _limits(v_max, a_max, o, 1)
    lap = line.gate_times()[-1] + shift

    def fresh(use: np.ndarray) -> PointMassLine:
        T, ph, _ = rf.retime(wp, lim, line.P, line.V, line.T, line.phases, use)
        if not o.descents:
            return replace(line, T=T, phases=ph)
        P, V, T, ph, _ = rf.vector_descent(wp, lim, off, line.P, line.V, T, ph, use, o.descents)
        return replace(line, P=P, V=V, T=T, phases=ph)

    if o.retimes <= 0:
        return line, poly, shift
    new, redone = fresh(use), False
    for _ in range(o.retimes):
        changed = (new.T != line.T) | np.any(new.phases != line.phases, axis=(1, 2))
        if not changed.any():
            break
        shaped, where = _verified(new, tau, checks)
        if shaped is not None:
            if new.gate_times()[-1] + shaped[1] < lap:
                return new, shaped[0], shaped[1]
            break
        before = use.copy()
        times = new.times
        for tc in where:  # every changed segment the filter window over a failure reaches
            reach = (times[1:] >= tc - 0.5 * tau) & (times[:-1] <= tc + 0.5 * tau)
            use &= ~(reach & changed)
        if np.array_equal(use, before):  # nothing left to take back there
            break
        taken, left = _taken_back(line, new, use, wp, lim)
        if left.sum() < use.sum() and not redone:  # it spread: the descent once more, round it
            new, redone = fresh(use), True
        else:
            new, use = taken, left
    return line, poly, shift


HALVE_S = 0.3  # s: a segment at least this long gets a free midpoint for the vector model


def _offsets(waypoints, P: np.ndarray) -> np.ndarray:
    """(n, 2) crossing offsets of points P in the waypoints' windows (0 where none)."""
    off = np.zeros((len(waypoints), 2))
    for k, w in enumerate(waypoints):
        if w.half > 0.0:
            d = P[k] - w.pos
            off[k] = (float(d @ w.frame[0]), float(d @ w.frame[2]))
    return off


def _split_phase(ph: np.ndarray, at: float) -> tuple[np.ndarray, np.ndarray]:
    """One axis's box profile (a1, t1, tc, a2, t2) cut at time `at`: the two profiles."""
    a1, t1, tc, a2, t2 = ph
    d1, d2 = min(at, t1), float(np.clip(at - t1, 0.0, tc))
    d3 = float(np.clip(at - t1 - tc, 0.0, t2))
    return np.array([a1, d1, d2, a2, d3]), np.array([a1, t1 - d1, tc - d2, a2, t2 - d3])


def _halved(waypoints, line: PointMassLine, world: World, keep: float, o: RacingOptions):
    """(waypoints, line) with every segment of at least HALVE_S s (but the run-out to a free
    end) cut at its middle: a midpoint window there (across the line, as wide as the room
    allows, MAX_WINDOW at most) that the vector descent may move, and its velocity. Two
    two-phase vector profiles are four phases: nearer the point-mass optimum's turning
    acceleration over a long segment than one (measured on aer1217: its two long segments
    lost 0.03 s each to the optimum). The same line: the box profiles are cut, not changed."""
    if o.retimes <= 0 or o.descents <= 0:
        return waypoints, line
    long = [j for j in range(len(line.T)) if line.T[j] >= HALVE_S
            and line.kinds[j + 1] != rf.KIND_FREE]  # fmt: skip
    if not long:
        return waypoints, line
    mids = line.times[long] + 0.5 * line.T[long]
    pm, vm, _ = _pm_states(line, mids, mids)
    wps, P, V, T, ph, kinds, sects = [], [], [], [], [], [], []
    for j, w in enumerate(waypoints):
        wps.append(w)
        P.append(line.P[j]), V.append(line.V[j]), kinds.append(line.kinds[j])
        sects.append(line.sections[j])
        if j == len(line.T):
            break
        if j not in long:
            T.append(line.T[j]), ph.append(line.phases[j])
            continue
        q = long.index(j)
        half_t = 0.5 * float(line.T[j])
        cut = [_split_phase(line.phases[j, i], half_t) for i in range(3)]
        m = _Waypoint(rf.KIND_PASS, pm[q].copy(), section=w.section, midway=True,
                      check=w.check, vcap=w.vcap, vel=vm[q].copy())  # fmt: skip
        m.frame = window_frame(vm[q])
        m.half = room_half(pm[q], world, keep, MAX_WINDOW)
        m.solved = vm[q].copy()
        wps.append(m)
        P.append(pm[q]), V.append(vm[q]), kinds.append(rf.KIND_PASS), sects.append(w.section)
        T.extend([half_t, float(line.T[j]) - half_t])
        ph.append(np.array([c[0] for c in cut])), ph.append(np.array([c[1] for c in cut]))
    halved = replace(line, P=np.array(P), V=np.array(V), T=np.array(T), phases=np.array(ph),
                     kinds=np.array(kinds), sections=np.array(sects))  # fmt: skip
    return wps, halved


def _taken_back(line: PointMassLine, tried: PointMassLine, use: np.ndarray, wp, lim):
    """`tried` with the segments `use` no longer allows back on `line`'s box profiles: both
    ends of each at `line`'s states (the descent never moves those), every other segment whose
    end that changes re-timed by the vector profile (below TAKE_BACK_STRETCH times the longer
    of its two times: the first of those that fits), else back on its box too, until nothing
    changes. No new search: a failed try costs a few segments, not another descent. Returns
    (the line, the `use` left)."""
    P, V, T, ph = tried.P.copy(), tried.V.copy(), tried.T.copy(), tried.phases.copy()
    use = use.copy()
    while True:
        for j in np.nonzero(~use)[0]:
            P[j : j + 2], V[j : j + 2] = line.P[j : j + 2], line.V[j : j + 2]
            T[j], ph[j] = line.T[j], line.phases[j]
        again = False
        for j in np.nonzero(use)[0]:
            ends = slice(j, j + 2)
            if np.array_equal(P[ends], tried.P[ends]) and np.array_equal(V[ends], tried.V[ends]):
                continue
            if np.array_equal(P[ends], line.P[ends]) and np.array_equal(V[ends], line.V[ends]):
                T[j], ph[j] = line.T[j], line.phases[j]  # both ends as the box line's
                continue
            q = _vector_between(P, V, int(j), max(float(tried.T[j]), float(line.T[j])), wp, lim)
            if q is None:
                use[j], again = False, True
            else:
                T[j], ph[j] = q
        if not again:
            return replace(tried, P=P, V=V, T=T, phases=ph), use


def _vector_between(P, V, j: int, longer: float, wp, lim):
    """(T, phases) of segment j's shortest vector profile below the first of TAKE_BACK_STRETCH
    times `longer` that fits (its feasible durations need not reach far up); None if none."""
    cap = min(lim.v_max, float(wp.vcap[j]))
    for stretch in TAKE_BACK_STRETCH:
        top = stretch * longer
        t, f1, fc = rf.vector_segment(P[j], V[j], P[j + 1], V[j + 1], top, cap, lim, 0.3, 16)
        if math.isfinite(t):
            ok, q = rf.vector_phases(P[j], V[j], P[j + 1], V[j + 1], t, f1, fc, cap, lim)
            return (t, q) if ok else None
    return None
