"""The racing line (`--trajectory time-optimal`): a compiled minimum-time line, verified.

1. Point mass (`planners.motion.racing_fast`, compiled): per-axis bang-bang segments from the start
   through a crossing point inside every gate's shrunk opening (crossing along the plan's
   direction, at least `min_gate_speed`, its lateral drift over the frame's depth inside the
   opening) to the end. The velocities come from the anchor's velocity search graph (a grid of
   speeds and directions per waypoint, the fastest chain by dynamic programming, the grid
   narrowed round it), the crossing points from compass steps between its rounds. Every instant
   keeps |v| <= v_max, |a| <= a_max and the thrust and lean limits (boxes inside those sets).
   Where the straight line between a section's ends cuts a part, the plan's corners in that
   section are waypoints too (windows round them): the planner's homotopy as the anchor's
   waypoints along the path. Once the line is verified, its segments are re-timed by a
   two-phase vector profile (common switch times, one acceleration per phase anywhere in the
   vehicle's set, not a box per axis) and its velocities and crossing points moved under that
   model (`_vector_timed`), kept where the result passes the same checks and is faster; then
   once more with its long segments halved (`_halved`: a free midpoint each, four phases). Before
   that, the windows the line crosses at their edge are slid under it (`_slid`), and the faster
   of the two lines under the vector model is kept.
2. Shaped: the acceleration is averaged over a window tau = 2 a_max / jerk_max (a box filter of
   the position). An average of points of a convex set stays in it, so speed, acceleration,
   thrust and lean limits still hold; a jump of at most 2 a_max across the window makes the jerk
   at most jerk_max; and the position moves at most a_max tau^2 / 24 (1.3 cm at 8 m/s^2,
   80 m/s^3), which the openings are shrunk by. The line stays exact: a piecewise cubic. From
   rest the jump is a_max, not 2 a_max, so the window at the start holds a virtual past
   (`start_history`) that wins back part of the tau / 2 the plain filter delays the start by.
3. Verified every <= 1 cm by the analytic checker (`World.segments_collide`, the world the
   plan was made on: under "inflate" its parts grown by the cover of their bounds), the gates
   passed in order, and the plan's side of every pole it does not fly over (the winding of the
   line against the plan's spline around each pole, gate to gate, is zero). A segment that
   cuts a part is first kept clear by the search itself (its candidates sampled every 4 cm
   against the parts grown by the margins, cheapest first); if it still cuts, or goes round a
   pole the other way, a waypoint on the plan's verified spline is added there (among the
   section's windows in the spline's order, `_guide_ordered`); every gate the shaped line
   misses gets the plan's approach points round it (all in one round: the rounds do not grow
   with the laps); and the line is solved again round what changed
   (`solve_windows`: the search over the waypoints within 5 of the changed ones, the rest of
   the chain kept, so a round costs its windows; `repairs` times at most), else
   `PlanningError` says where. Last, an added waypoint the line stops at (the apex of a
   U-turn round a gate's frame pinned on the plan's path) is dropped where the line without
   it passes every check and is faster (`_unstopped`).

Limits the line cannot meet at all (an opening closed by the margins, a gate outside the
arena, a crossing speed at the speed limit) are `UnflyableGate` naming the gate: a flight
error, never a fallback. Every line is bounded: `grid_rounds` of the search per solve,
`repairs` solves, `total_limit_s` of CPU (0.2 s in flight).

`--refine` goes on with the CasADi / IPOPT program (`planners.motion.racing_refine`) from this line.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.interpolate import CubicHermiteSpline, PPoly

from collision import kernel
from collision.gates import (
    free_opening,
    gate_crossings,
    gate_inflation,
    gates_passed,
    valid_crossings,
)
from collision.shapes import BoxPart, CylinderPart
from collision.world import World
from planners.errors import PlanningError
from planners.motion import racing_fast as rf
from planners.motion.clearance import min_clearance, part_distances
from planners.motion.corridor import nearest_points
from planners.motion.curve import Trajectory
from planners.motion.racing_sensing import (
    anchor_entries,
    apply_zones,
    line_passes,
    order_passes,
    zone_entries,
)
from planners.motion.racing_trajectory import as_trajectory
from planners.motion.racing_types import METHOD, RacingInfo, RacingOptions, UnflyableGate
from planners.motion.racing_warm import FROZEN_REACH, SEEDED_ROUNDS, flown_crossings
from planners.motion.settings import A_MAX, V_MAX
from planners.motion.spline import PathCurve, Piece

GRAVITY = rf.GRAVITY
CHECK_SPACING = 0.01  # m: dense samples at most this far apart (at the line's top speed)
WINDOW_PUSH = 0.12  # m beyond the margins a repair's window is moved out from the part
MAX_WINDOW = 0.4  # m: half-width of a window at most
CORNER_PUSH = 0.12  # m beyond the margins a plan's corner is moved out from its part
CORNER_WINDOW = 0.1  # m: half-width of a window round a corner of the plan at most
# a replan's line: bounded
# a re-solve in flight: 4 repairs, 8 rounds; under a wall-clock deadline (`timed`: the
# replan's 50 ms wait) 0.2 s of CPU at most, and no polish begun after POLISH_IN_FLIGHT_S
IN_FLIGHT = {"repairs": 4, "grid_rounds": 8, "total_limit_s": 0.2, "unstops": 1, "openings": True,
             "slides": 0, "halvings": 0}  # fmt: skip
POLISH_IN_FLIGHT_S = 0.02
CHECK_STEP = 0.04  # m between the samples of a segment the search keeps clear
CHECK_GROW = 0.005  # m the search keeps beyond the line's margins (its check is coarser)
WINDOW_SLACK = 0.008  # m a window keeps inside that clearance (its edge would touch)
MIN_WAYPOINT_GAP = 0.25  # m: a repair nearer an added waypoint narrows it instead
# ... if the cut is within this (plus the window's half width) of it: a cut further off is not
# that window's doing (measured: lsy-level2's line narrowed a window 0.17 m from a cut 8 times)
NARROW_REACH = 0.2  # m
UNSTOP_REACH = 3  # waypoints each side of a dropped stop re-solved (5 cost more, gained less)
UNSTOP_MISSES = 2  # the line's stops are left as they are after this many kept in a row
# a segment one end of which a failed try takes back may need longer than either of its times
TAKE_BACK_STRETCH = (1.0, 1.15, 1.35, 1.6)
STOP_SPEED = 0.05  # m/s: an added waypoint the line crosses slower than this is a stop
# A ground start (lsy's clock) climbs before it turns: below GROUND_CLEAR above the start the
# line keeps within GROUND_REACH of it sideways, else the drone, leaning into the turn, touches
# the ground (measured on lsy level 2: the line dashed sideways at 1.5 cm and crashed)
GROUND_CLEAR = 0.05  # m
GROUND_REACH = 0.03  # m
CLIMB_M = GROUND_CLEAR  # m a ground start's point mass climbs straight up before the search


# ---- the problem ----------------------------------------------------------------------------


@dataclass
class _Waypoint:
    kind: int
    pos: np.ndarray  # gate centre, fixed point
    frame: np.ndarray = field(default_factory=lambda: np.eye(3))
    half: float = 0.0
    cross: float = 1.0
    depth: float = 0.0  # half-depth of the gate's frame along its normal
    vel: np.ndarray = field(default_factory=lambda: np.zeros(3))  # fixed or initial
    offset: tuple[float, float] = (0.0, 0.0)  # initial crossing offset in the opening
    section: int = 0  # gate-to-gate section it lies in (the i-th gate ends section i)
    gate_id: int | None = None
    solved: np.ndarray | None = None  # its velocity in the last solve (a re-solve's start)
    check: bool = False  # the search keeps the segment from here clear of the parts
    dirty: bool = True  # changed since the last solve (a repair re-solves round these)
    frozen: bool = False  # a window's fixed end (its solved state, not the line's own end)
    vcap: float = math.inf  # the speed limit of the segment from here (racing_sensing's zones)
    zone: bool = False  # the window where the line enters a speed zone (not a repair's)
    opening: bool = False  # a window in the opening of a gate passed on the way to another
    guide_t: float | None = None  # the guide's time at the window (else its nearest point's)
    midway: bool = False  # a long segment's midpoint, free for the vector model (`_halved`)


@dataclass(frozen=True)
class PointMassLine:
    """The solved point-mass line: waypoint states, segment durations, per-axis phases."""

    P: np.ndarray  # (n, 3)
    V: np.ndarray  # (n, 3)
    T: np.ndarray  # (n - 1,)
    phases: np.ndarray  # (n - 1, 3, 5) a1, t1, tc, a2, t2
    kinds: np.ndarray
    sections: np.ndarray
    sweeps: int
    cpu_s: float
    # the vehicle's limits the line was searched under (their accelerations: a_max, thrust,
    # tan_tilt; 0: none), what a start at rest's virtual past keeps within (`start_history`);
    # None: the first segment's per-axis box
    accel_set: rf.Limits | None = None

    @property
    def times(self) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(self.T)])

    def gate_times(self) -> np.ndarray:
        return self.times[np.nonzero(self.kinds == rf.KIND_GATE)[0]]

    @property
    def lap(self) -> float:
        """Start to the last gate."""
        g = self.gate_times()
        return float(g[-1]) if len(g) else float(self.times[-1])


def _limits(v_max: float, a_max: float, o: RacingOptions, rounds: int) -> rf.Limits:
    thrust = o.thrust_accel_max or 0.0
    tan_tilt = math.tan(o.max_tilt) if o.max_tilt is not None else 0.0
    return rf.Limits(a_max, v_max, thrust, tan_tilt, o.min_gate_speed, o.grid, rounds,
                     o.share_steps, CHECK_STEP)  # fmt: skip


def filter_window(a_max: float, o: RacingOptions) -> float:
    """tau: a jump of 2 a_max averaged over tau is a jerk of jerk_max."""
    return 2.0 * a_max / o.jerk_limit(a_max)


def shaping_shift(a_max: float, o: RacingOptions) -> float:
    """How far the shaped line may stray from the point mass's: a_max tau^2 / 24."""
    return a_max * filter_window(a_max, o) ** 2 / 24.0


def check_gates(track, v_max: float, a_max: float, o: RacingOptions, arena_low, arena_high):
    """`UnflyableGate` for the first gate no line can cross within the limits."""
    if o.thrust_accel_max is not None and o.thrust_accel_max <= GRAVITY:
        raise UnflyableGate(
            f"racing line: thrust_accel_max {o.thrust_accel_max:g} m/s^2 cannot hold the "
            f"drone up against gravity ({GRAVITY} m/s^2): no gate can be reached"
        )
    shift = shaping_shift(a_max, o)
    for gid in track.order:
        gate = track.gate(gid)
        if o.min_gate_speed >= v_max:
            raise UnflyableGate(
                f"racing line: gate {gid} must be crossed at {o.min_gate_speed:g} m/s "
                f"(min_gate_speed), not below the speed limit v_max {v_max:g} m/s"
            )
        half = free_opening(gate, track.margins) / 2 - o.line_margin - shift - WINDOW_SLACK
        if half <= 0:
            raise UnflyableGate(
                f"racing line: gate {gid}'s opening {gate.kind.opening:g} m shrunk by the "
                f"inflation {gate_inflation(track.margins):g} m on each side (and margin "
                f"{o.line_margin:g} m, shaping {shift:.3f} m) leaves nothing to fly through"
            )
        c = np.asarray(gate.center, dtype=float)
        if np.any(c < np.asarray(arena_low) - half) or np.any(c > np.asarray(arena_high) + half):
            raise UnflyableGate(
                f"racing line: gate {gid}'s opening at ({c[0]:.3f}, {c[1]:.3f}, {c[2]:.3f}) "
                "lies outside the arena (less the margin): it cannot be crossed"
            )


def _guide_sections(guide: Trajectory) -> np.ndarray:
    return np.array([0.0, *guide.gate_times, guide.duration])


def _frame_depth(world: World, gid: int, centre: np.ndarray, normal: np.ndarray) -> float:
    """How far the gate's (inflated) bars reach along its normal from its centre."""
    depth = 0.0
    for part in world.parts:
        if part.name.startswith(f"gate {gid} ") and isinstance(part, BoxPart):
            reach = float(np.abs(part.axes @ normal) @ part.half)
            depth = max(depth, abs(float((part.center - centre) @ normal)) + reach)
    return depth


def _waypoints(
    plan, world, guide: Trajectory, v_max: float, a_max: float, o: RacingOptions, start_vel=None
):
    track = plan.track
    wp = np.asarray(plan.waypoints, dtype=float)
    shift = shaping_shift(a_max, o)
    out = [_Waypoint(rf.KIND_START, np.asarray(guide.start, dtype=float), section=0)]
    if start_vel is not None:  # in flight: the current velocity, inside the speed limit
        v0 = np.asarray(start_vel, dtype=float)
        out[0].vel = v0 * min(1.0, 0.999 * v_max / max(float(np.linalg.norm(v0)), 1e-12))
    gp, gv, _ = guide.states(np.asarray(guide.gate_times, dtype=float))
    for k, (gid, (i, j)) in enumerate(zip(track.order, plan.gate_segments, strict=True)):
        gate = track.gate(gid)
        frame = np.asarray(gate.frame, dtype=float)
        direction = 1.0 if float((wp[j] - wp[i]) @ frame[1]) > 0 else -1.0
        half = free_opening(gate, track.margins) / 2 - o.line_margin - shift - WINDOW_SLACK
        c = np.asarray(gate.center, dtype=float)
        local = frame @ (gp[k] - c)
        depth = _frame_depth(world, gid, c, frame[1]) + o.line_margin
        out.append(
            _Waypoint(
                rf.KIND_GATE,
                c,
                frame,
                half,
                direction,
                vel=gv[k].copy(),
                offset=(
                    float(np.clip(local[0], -half, half)),
                    float(np.clip(local[2], -half, half)),
                ),
                section=k,
                gate_id=gid,
                depth=depth,
            )
        )
    n = len(track.order)
    if track.goal is not None:
        out.append(_Waypoint(rf.KIND_END, np.asarray(track.goal, dtype=float), section=n))
    else:
        out.append(_Waypoint(rf.KIND_FREE, np.asarray(guide.end, dtype=float), section=n))
    return out


def _grid_range(w: _Waypoint, v_max: float, o: RacingOptions, warm: bool) -> np.ndarray:
    """Waypoint w's (speed, yaw, pitch) ranges: everything the cone allows, or round its last
    velocity after a repair."""
    cone_u = cone_w = rf.CONE
    if w.kind == rf.KIND_GATE and w.depth > 0:
        cone_u = min(rf.CONE, math.atan(max(w.half - abs(w.offset[0]), 0.0) / w.depth))
        cone_w = min(rf.CONE, math.atan(max(w.half - abs(w.offset[1]), 0.0) / w.depth))
    lo = o.min_gate_speed if w.kind == rf.KIND_GATE else 0.0
    rng = np.array([[lo, 0.999 * v_max], [-cone_u, cone_u], [-cone_w, cone_w]])
    if warm and w.solved is not None:
        local = w.frame @ w.solved
        s = float(np.linalg.norm(w.solved))
        if s > 1e-6:
            centre = (
                s,
                math.atan2(local[0], max(w.cross * local[1], 1e-9)),
                math.asin(float(np.clip(local[2] / s, -1.0, 1.0))),
            )
            half = (0.2 * v_max, 0.3, 0.3)
            for d in range(3):
                width = min(2 * half[d], rng[d, 1] - rng[d, 0])
                a = float(np.clip(centre[d] - 0.5 * width, rng[d, 0], rng[d, 1] - width))
                rng[d] = (a, a + width)
    return rng


def _problem(waypoints: list[_Waypoint], tail_weight: float, geo) -> rf.Waypoints:
    """The kernels' view of the waypoints (the start's and the goal's velocity fixed)."""
    if geo is None:
        geo = (np.zeros((6, 0)), np.zeros((0, 17)))
    n = len(waypoints)
    kind = np.array([w.kind for w in waypoints], dtype=np.int64)
    weight = np.ones(n - 1)
    if kind[-1] in (rf.KIND_END, rf.KIND_FREE) and not waypoints[-1].frozen:
        weight[-1] = tail_weight
    fixed_vel = (rf.KIND_START, rf.KIND_END)
    return rf.Waypoints(
        kind,
        np.array([w.pos for w in waypoints], dtype=float),
        np.array([w.frame for w in waypoints], dtype=float),
        np.array([w.cross for w in waypoints], dtype=float),
        np.array([w.half for w in waypoints], dtype=float),
        np.array([w.depth for w in waypoints], dtype=float),
        np.array([w.vel if w.kind in fixed_vel else np.zeros(3) for w in waypoints]),
        weight,
        np.array([w.check for w in waypoints[:-1]], dtype=np.bool_),
        *geo,
        np.array([w.vcap for w in waypoints[:-1]], dtype=float),
    )


def _line(waypoints, wp: rf.Waypoints, lim: rf.Limits, off, vel, vmin: float, cpu0: float):
    """The solved velocities and crossings as a line (each waypoint keeps its solution)."""
    P, Vel, T, ph, ok = rf.profiles(wp, lim, off, vel)
    if not ok or not np.all(np.isfinite(T)):
        raise PlanningError("racing line: an axis could not be re-timed to its segment")
    for k, w in enumerate(waypoints):
        w.solved, w.offset = Vel[k].copy(), (float(off[k, 0]), float(off[k, 1]))
        w.dirty = False
    line = PointMassLine(P, Vel, T, ph, wp.kind, np.array([w.section for w in waypoints]),
                         lim.rounds, time.process_time() - cpu0, lim)  # fmt: skip
    short = _crossing_shortfall(line, waypoints, vmin)
    if short:
        raise PlanningError(f"racing line: {short}")
    return line


def solve_point_mass(
    waypoints: list[_Waypoint],
    v_max: float,
    a_max: float,
    o: RacingOptions,
    *,
    tail_weight: float = 0.05,
    warm: bool = False,
    geo: tuple[np.ndarray, np.ndarray] | None = None,
) -> PointMassLine:
    """The graph search over the waypoints' velocities and crossing points
    (`planners.motion.racing_fast.search`); `warm`: round each waypoint's last solution (after a
    repair), with fewer rounds. Each waypoint keeps its solution for the next solve."""
    cpu0 = time.process_time()
    wp = _problem(waypoints, tail_weight, geo)
    rounds = o.warm_rounds if warm else o.grid_rounds
    lim = _limits(v_max, a_max, o, rounds)
    # inside each window (a repair may have narrowed it round its last crossing)
    half = np.array([[w.half] for w in waypoints], dtype=float)
    off = np.clip(np.array([w.offset for w in waypoints], dtype=float), -half, half)
    vel = wp.vfix.copy()
    rng = np.array([_grid_range(w, v_max, o, warm) for w in waypoints])
    cost = rf.search(wp, lim, off, vel, rng)
    if not math.isfinite(cost):
        raise PlanningError("racing line: no velocities join the waypoints within the limits")
    return _line(waypoints, wp, lim, off, vel, o.min_gate_speed, cpu0)


def frozen_solve(waypoints, v_max: float, a_max: float, o: RacingOptions, geo, seed_from):
    """The search over what changed only: the waypoints the flown line still crosses as they
    are keep its crossing and velocity (`racing_warm.flown_crossings`), the others and those
    within `FROZEN_REACH` of them are searched (`solve_windows`, the changed ones over their
    whole grid), the chain then re-timed. None (the waypoints as they were: the caller
    searches cold) when the flown line serves no waypoint or the kept states do not join."""
    saved = [w.offset for w in waypoints]
    ok = flown_crossings(waypoints, seed_from, v_max, o.min_gate_speed)
    line = None
    if any(ok):
        dirty = [0] + [k for k, w in enumerate(waypoints) if not ok[k] and not _fixed_kind(w)]
        for k in dirty:
            if not _fixed_kind(waypoints[k]):
                waypoints[k].solved = None
        try:
            line = solve_windows(waypoints, dirty, v_max, a_max,
                                 replace(o, warm_rounds=SEEDED_ROUNDS), tail_weight=o.tail_weight,
                                 geo=geo, reach=FROZEN_REACH)  # fmt: skip
        except PlanningError:
            line = None
    if line is not None:
        return line
    for w, off in zip(waypoints, saved, strict=True):
        w.solved, w.offset, w.dirty = None, off, True
    return None


def _fixed_kind(w: _Waypoint) -> bool:
    return w.kind not in (rf.KIND_GATE, rf.KIND_PASS)


def _frozen(w: _Waypoint, kind: int) -> _Waypoint:
    """w as the fixed end of a window: its solved crossing point and velocity, nothing free."""
    u, v = w.offset
    point = w.pos + u * w.frame[0] + v * w.frame[2] if w.half > 0 else w.pos
    return replace(w, kind=kind, pos=np.asarray(point, float), half=0.0, offset=(0.0, 0.0),
                   vel=np.asarray(w.solved, float).copy(), frozen=True)  # fmt: skip


def windows(dirty: list[int], n: int, reach: int) -> list[tuple[int, int]]:
    """Disjoint index ranges [a, b] holding every changed waypoint `reach` deep inside (the
    ends a and b stay as solved, unless they are the line's own start or end)."""
    out: list[tuple[int, int]] = []
    for k in sorted(set(dirty)):
        a, b = max(0, k - reach), min(n - 1, k + reach)
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


def solve_windows(
    waypoints: list[_Waypoint],
    dirty: list[int],
    v_max: float,
    a_max: float,
    o: RacingOptions,
    *,
    tail_weight: float = 0.05,
    geo: tuple[np.ndarray, np.ndarray] | None = None,
    reach: int = 5,
) -> PointMassLine:
    """A repair's re-solve, local: the graph search over the waypoints within `reach` of the
    changed ones only (5: narrower windows lose lap time), the rest of the chain kept as
    solved (the window's ends fixed at their solved states), then the whole line re-timed.
    Linear in the waypoints: a repair costs its window, not the line."""
    cpu0 = time.process_time()
    n = len(waypoints)
    for a, b in windows(dirty, n, reach):
        sub = list(waypoints[a : b + 1])
        if a > 0:
            sub[0] = _frozen(sub[0], rf.KIND_START)
        if b < n - 1:
            sub[-1] = _frozen(sub[-1], rf.KIND_END)
        solve_point_mass(sub, v_max, a_max, o, tail_weight=tail_weight, warm=True, geo=geo)
        for k in range(1 if a > 0 else 0, len(sub) - (1 if b < n - 1 else 0)):
            waypoints[a + k].solved, waypoints[a + k].offset = sub[k].solved, sub[k].offset
    for w in waypoints:
        w.dirty = False
    wp = _problem(waypoints, tail_weight, geo)
    lim = _limits(v_max, a_max, o, o.warm_rounds)
    off = np.array([w.offset for w in waypoints], dtype=float)
    vel = np.array([w.solved if w.solved is not None else np.zeros(3) for w in waypoints])
    return _line(waypoints, wp, lim, off, vel, o.min_gate_speed, cpu0)


def _crossing_shortfall(line: PointMassLine, waypoints, vmin: float) -> str:
    for k, w in enumerate(waypoints):
        if w.kind == rf.KIND_GATE and w.cross * float(line.V[k] @ w.frame[1]) < vmin - 1e-6:
            return f"gate {w.gate_id} is crossed slower than min_gate_speed {vmin:g} m/s"
    return ""


# ---- the point mass as a polynomial, and its shaping ----------------------------------------


def point_mass_poly(line: PointMassLine) -> PPoly:
    """Position of the point-mass line, piecewise quadratic in time (breaks at every switch)."""
    starts = line.times[:-1]
    breaks = [line.times]
    for j in range(len(line.T)):
        for i in range(3):
            a1, t1, tc, a2, t2 = line.phases[j, i]
            breaks.append(starts[j] + np.array([t1, t1 + tc]))
    x = np.unique(np.clip(np.concatenate(breaks), 0.0, line.times[-1]))
    x = x[np.concatenate([[True], np.diff(x) > 1e-12])]
    p, v, a = _pm_states(line, x[:-1], 0.5 * (x[:-1] + x[1:]))
    c = np.zeros((3, len(x) - 1, 3))
    c[0], c[1], c[2] = a / 2, v, p
    return PPoly(c, x)


def _pm_states(line: PointMassLine, t: np.ndarray, t_acc: np.ndarray):
    """(p, v) at t and a at t_acc (inside the same intervals), from the phases."""
    times = line.times
    p = np.zeros((len(t), 3))
    v = np.zeros((len(t), 3))
    a = np.zeros((len(t), 3))
    for out_a, tt, want_pv in ((a, t_acc, False), (None, t, True)):
        j = np.clip(np.searchsorted(times, tt, side="right") - 1, 0, len(line.T) - 1)
        local = tt - times[j]
        for i in range(3):
            a1, t1, tc, a2, t2 = (line.phases[j, i, q] for q in range(5))
            x0, v0 = line.P[j, i], line.V[j, i]
            d1 = np.minimum(local, t1)
            d2 = np.clip(local - t1, 0.0, tc)
            d3 = np.clip(local - t1 - tc, 0.0, t2)
            vc = v0 + a1 * t1
            if want_pv:
                p[:, i] = x0 + v0 * d1 + 0.5 * a1 * d1**2 + vc * d2 + vc * d3 + 0.5 * a2 * d3**2
                v[:, i] = v0 + a1 * d1 + a2 * d3
            else:
                out_a[:, i] = np.where(
                    local < t1,
                    a1,
                    np.where(local < t1 + tc, 0.0, np.where(local < t1 + tc + t2, a2, 0.0)),
                )
    return p, v, a


def shaped_poly(line: PointMassLine, tau: float, moving_start: bool = False) -> PPoly:
    """The box-filtered position (1/tau) * integral of p over [t - tau/2, t + tau/2], exact
    (cubic between the switch times shifted by +-tau/2). A start in flight: time 0 is the
    point mass's 0 (extended back at its velocity). A start at rest: time 0 is the point
    mass's `lead - tau/2` (`start_history`: the window then holds a virtual past that leaves the
    filtered line at rest there), so the lap loses tau/2 - lead to the shaping, not tau/2."""
    return _shaped(line, tau, moving_start)[0]


def _shaped(
    line: PointMassLine, tau: float, moving_start: bool, climb: Lift | None = None
) -> tuple[PPoly, float]:
    """(the shaped line, `shift`: its time minus the point mass's); `climb`: a ground start's
    climb flown first (its time is in `shift`)."""
    if climb is not None:
        poly, shift = _shaped(climb.before(line), tau, moving_start)
        return poly, shift + climb.T
    q = point_mass_poly(line)
    h = 0.5 * tau
    x = q.x
    p_end = q(x[-1])
    if moving_start:  # before the start: flying on at the start velocity
        pre = np.zeros((3, 1, 3))
        pre[1, 0], pre[2, 0] = line.V[0], line.P[0] - line.V[0] * tau
        pre_x = np.array([x[0] - tau])
        lead = h
    else:  # a virtual past at rest, then three steps of acceleration ending at rest at P[0]
        lead, pre, pre_x = start_history(line, q, tau)
    post = np.zeros((3, 1, 3))
    post[2, 0] = p_end
    ext = PPoly(
        np.concatenate([pre, q.c, post], axis=1),
        np.concatenate([pre_x, x, [x[-1] + tau]]),
    )
    anti = ext.antiderivative()
    lo, hi = x[0] - h + lead, x[-1] + h
    grid = np.unique(np.concatenate([x - h, x + h, pre_x + h, pre_x - h, [lo]]))
    grid = grid[(grid >= lo - 1e-12) & (grid <= hi + 1e-12)]
    grid = np.unique(np.clip(grid, lo, hi))
    grid = grid[np.concatenate([[True], np.diff(grid) > 1e-12])]
    val = (anti(grid + h) - anti(grid - h)) / tau
    der = (ext(grid + h) - ext(grid - h)) / tau
    shift = -lo
    return CubicHermiteSpline(grid + shift, val, der), shift


START_STEPS = 3  # pieces of constant acceleration in the virtual past of a start at rest


def _history_pieces(lead: float, tau: float, x: np.ndarray, p0: np.ndarray):
    """The virtual past over [lead - tau, 0] (START_STEPS equal pieces of acceleration x
    (START_STEPS, 3)), integrated back from rest at p0: PPoly coefficients (3, pieces, 3) and
    the pieces' left breaks."""
    L = tau - lead
    e = np.linspace(-L, 0.0, START_STEPS + 1)
    c = np.zeros((3, START_STEPS, 3))
    p, v = np.asarray(p0, float).copy(), np.zeros(3)
    for k in range(START_STEPS - 1, -1, -1):  # backwards from (p0, 0) at time 0
        d = e[k + 1] - e[k]
        v = v - x[k] * d
        p = p - v * d - 0.5 * x[k] * d * d
        c[0, k], c[1, k], c[2, k] = 0.5 * x[k], v, p
    return c, e[:-1]


def start_history(line: PointMassLine, q: PPoly, tau: float):
    """The lead (s, in [0, tau / 2)) a start at rest gains over a plain filter, and the virtual
    past that makes it: accelerations over [lead - tau, 0] whose filtered average, with the
    line's first `lead` s, is at rest at the start (zero mean acceleration, velocity and
    displacement over the window). They keep within the vehicle's accelerations
    (`accel_set`; else each axis within its first segment's box, inside that set), so every
    filtered instant, an average of points of that convex set, keeps every limit and the jerk
    stays within 2 a_max / tau; and the filtered start never backs away from
    the direction it sets off in. The largest lead that does, by bisection; 0 if none."""
    p0 = line.P[0]
    bound = np.max(np.abs(line.phases[0, :, [0, 3]]), axis=0)  # (3,) first segment's |a|
    span = np.concatenate([np.linspace(0.0, min(tau, q.x[-1]), 65), q.x[q.x < tau]])
    low, high = q(span).min(axis=0), q(span).max(axis=0)  # where the line's start goes
    anti = q.antiderivative()
    vel = q.derivative()
    v_top = float(np.linalg.norm(vel(q.x), axis=1).max())  # piecewise linear: at the breaks
    h = 0.5 * tau

    def solve(lead: float):
        L, R = tau - lead, min(lead, q.x[-1])
        m = np.vstack([vel(R), q(R) - p0, anti(R) - anti(0.0) - R * p0])
        e = np.linspace(-L, 0.0, START_STEPS + 1)
        W = np.array([np.diff(e), -np.diff((e + L) ** 2 / 2), np.diff((e + L) ** 3 / 6)])
        x = np.linalg.solve(W, -m)  # (steps, 3): W is a Vandermonde-like, never singular
        if line.accel_set is not None:
            inside = all(rf.accel_excess(*a, line.accel_set) <= 1 + 1e-9 for a in x)
            return x if inside else None
        return None if np.any(np.abs(x) > bound * (1 + 1e-9) + 1e-12) else x

    def flies_out(lead: float, x: np.ndarray) -> bool:
        """The filtered start, while the window holds the past: it goes nowhere the line's
        own first tau s do not (per axis), nor tops the line's speed."""
        c, b = _history_pieces(lead, tau, x, p0)
        ext = PPoly(np.concatenate([c, q.c], axis=1), np.concatenate([b, q.x]))
        anti_e = ext.antiderivative()
        s = np.linspace(lead - h, h, 24)  # window centres while the past is in the window
        at = (anti_e(s + h) - anti_e(s - h)) / tau
        inside = np.all((at >= low - 1e-9) & (at <= high + 1e-9))
        speed = np.linalg.norm((ext(s + h) - ext(s - h)) / tau, axis=1)
        return bool(inside and np.all(speed <= v_top * (1 + 1e-9)))

    best, best_x = 0.0, None
    lo, hi = 0.0, min(0.3 * tau, float(q.x[-1]))
    for _ in range(14):
        mid = 0.5 * (lo + hi)
        x = solve(mid)
        if x is not None and flies_out(mid, x):
            best, best_x, lo = mid, x, mid
        else:
            hi = mid
    if best_x is None:  # at rest over the whole window: the plain filter
        pre = np.zeros((3, 1, 3))
        pre[2, 0] = p0
        return 0.0, pre, np.array([q.x[0] - tau])
    c, b = _history_pieces(best, tau, best_x, p0)
    return best, c, b


# ---- verification and repair ----------------------------------------------------------------


def dense_times(poly: PPoly, v_top: float) -> np.ndarray:
    """Times covering every interval with samples <= CHECK_SPACING apart at `v_top`."""
    x = poly.x
    per = np.maximum(1, np.ceil(np.diff(x) * max(v_top, 1e-3) / CHECK_SPACING).astype(int))
    parts = [x[i] + (x[i + 1] - x[i]) * np.arange(n) / n for i, n in enumerate(per)]
    return np.concatenate(parts + [x[-1:]])


def _winding(loop: np.ndarray, c: np.ndarray) -> float:
    d = loop[:, :2] - c
    ang = np.arctan2(d[:, 1], d[:, 0])
    step = np.diff(np.concatenate([ang, ang[:1]]))
    step = (step + np.pi) % (2 * np.pi) - np.pi
    return float(step.sum() / (2 * np.pi))


def guide_sections(guide: Trajectory) -> list[np.ndarray]:
    """The plan's spline sampled 200 times per gate-to-gate section (the homotopy's reference,
    the same every round)."""
    b = _guide_sections(guide)
    return [guide.states(np.linspace(b[s], b[s + 1], 200))[0] for s in range(len(b) - 1)]


def homotopy_problems(
    pts: np.ndarray,
    t: np.ndarray,
    section_times: np.ndarray,
    guide: Trajectory,
    world: World,
    sampled: list[np.ndarray] | None = None,
) -> list[tuple[int, int]]:
    """(section, pole index) where the line goes round a pole on the other side from the
    plan's spline (the loop line-then-spline-backwards winds round it); every pole of a
    section at once, `sampled` the spline's `guide_sections` if already made."""
    sampled = guide_sections(guide) if sampled is None else sampled
    poles = [(i, p) for i, p in enumerate(world.parts) if isinstance(p, CylinderPart)]
    if not poles:
        return []
    index = np.array([i for i, _ in poles])
    xy = np.array([p.xy for _, p in poles], dtype=float)  # (P, 2)
    z_high = np.array([p.z_high for _, p in poles], dtype=float)
    out = []
    for s in range(len(section_times) - 1):
        m = (t >= section_times[s]) & (t <= section_times[s + 1])
        if m.sum() < 2:
            continue
        g = sampled[s]
        line = pts[m]
        z_low = min(float(line[:, 2].min()), float(g[:, 2].min()))
        # over the top: no side to keep (the kernel judges the clearance)
        keep = (z_low <= z_high) & ~_over_all(line, xy, z_high) & ~_over_all(g, xy, z_high)
        if not keep.any():
            continue
        loop = np.concatenate([line, g[::-1]])
        for q in np.nonzero(keep & (np.abs(_windings(loop, xy[keep], keep)) > 0.5))[0]:
            out.append((s, int(index[q])))
    return out


def _over_all(pts: np.ndarray, xy: np.ndarray, z_high: np.ndarray) -> np.ndarray:
    """`_over` for every pole (P,): above it where the path comes nearest it."""
    d = np.linalg.norm(pts[:, None, :2] - xy[None], axis=2)  # (M, P)
    k = np.argmin(d, axis=0)
    return pts[k, 2] > z_high


def _windings(loop: np.ndarray, xy: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """`_winding` of the loop round every kept centre, as a (P,) array (0 where not kept)."""
    out = np.zeros(len(keep))
    d = loop[:, None, :2] - xy[None]  # (L, K, 2)
    ang = np.arctan2(d[..., 1], d[..., 0])
    step = np.diff(np.concatenate([ang, ang[:1]]), axis=0)
    step = (step + np.pi) % (2 * np.pi) - np.pi
    out[keep] = step.sum(axis=0) / (2 * np.pi)
    return out


def _guide_point(
    guide: Trajectory, section: int, target: np.ndarray, avoid: list[np.ndarray] = ()
) -> tuple[np.ndarray, np.ndarray, float] | None:
    """The plan's spline point (its velocity, its time) nearest `target` within a section, at
    least MIN_WAYPOINT_GAP / 2 from every point of `avoid`; None if there is none."""
    b = _guide_sections(guide)
    t = np.linspace(b[section], b[section + 1], 400)[1:-1]
    p, v, _ = guide.states(t)
    ok = np.ones(len(p), dtype=bool)
    for q in avoid:
        ok &= np.linalg.norm(p - q, axis=1) >= 0.5 * MIN_WAYPOINT_GAP
    if not ok.any():
        return None
    d = np.where(ok, np.linalg.norm(p - target, axis=1), np.inf)
    k = int(np.argmin(d))
    return p[k], v[k], float(t[k])


def _pushed(
    point: np.ndarray, target: np.ndarray, world: World, keep: float, push: float = 0.12
) -> np.ndarray:
    """`point` (on the plan's spline) moved away from the part nearest `target` along the
    part's normal, as far as WINDOW_PUSH beyond `keep` while it stays that clear of every part:
    the plan's side of the part, with room for a window."""
    d = part_distances(np.asarray(target, float)[None, :], world.parts)[0]
    part = world.parts[int(np.argmin(d))]
    q = nearest_points(point[None, :], part)[0]
    out = point - q
    if np.linalg.norm(out) < 1e-9:
        return point
    out /= np.linalg.norm(out)
    for extra in (push, 0.66 * push, 0.33 * push):
        c = q + out * (keep + extra)
        if float(np.linalg.norm(c - q)) <= float(np.linalg.norm(point - q)):
            break  # the spline is already further out
        if float(part_distances(c[None, :], world.parts).min()) >= keep + 0.5 * extra:
            return c
    return point


def _anchor_blocked(waypoints, plan, world: World, keep: float) -> None:
    """Where the straight line between a section's ends (the start, gates' centres, the end)
    cuts a part, the plan's path corners inside that section (between its approach points)
    become windows, in path order, every segment there kept clear by the search: the
    planner's homotopy as the anchor's waypoints along the path."""
    wp = np.asarray(plan.waypoints, dtype=float)
    segs = list(plan.gate_segments)
    ends = [w for w in waypoints if w.kind != rf.KIND_PASS]
    for section in range(len(ends) - 1):
        a, b = ends[section].pos, ends[section + 1].pos
        if not world.segments_collide(a[None], b[None])[0]:
            continue
        first = segs[section - 1][1] + 1 if section > 0 else 1
        last = segs[section][0] if section < len(segs) else len(wp) - 1
        ks = list(range(first, last))
        # a path that goes round a gate's frame to reach its side: its approach point too
        if ends[section].kind == rf.KIND_GATE and ks and _behind(ends[section], wp[ks[0]]) < 0:
            ks.insert(0, first - 1)
        if ends[section + 1].kind == rf.KIND_GATE:
            before = wp[ks[-1]] if ks else ends[section].pos
            if _behind(ends[section + 1], before) > 0:
                ks.append(last)
        groups: list[list[int]] = []  # corners nearer than MIN_WAYPOINT_GAP count as one
        for k in ks:
            if groups and np.linalg.norm(wp[k] - wp[groups[-1][0]]) < MIN_WAYPOINT_GAP:
                groups[-1].append(k)
            else:
                groups.append([k])
        for g in groups:
            k = g[len(g) // 2]
            point = _pushed(wp[k], wp[k], world, keep, CORNER_PUSH)
            tangent = wp[g[-1] + 1] - wp[g[0] - 1]
            _place(waypoints, section, point, tangent, world, keep, CORNER_WINDOW)


OPENING_END = 0.1  # of a section's samples: a crossing this near its ends is its gates' own
OPENING_ROOM = 0.1  # m round an opening (sideways) kept for its windows
APEX_BEYOND = 0.05  # m past the frame's depth a turn back through a gate just passed reaches


def _through_openings(waypoints, guide: Trajectory, sampled, track, world, o: RacingOptions,
                      a_max: float, keep: float):  # fmt: skip
    """Where the plan's spline (`sampled`: its `guide_sections`) crosses a gate's opening
    between the crossings of the order (lsy level 2's route goes out through gate 3 and back
    through it to gate 4), two windows
    across that opening, at the entry and exit faces of its frame: centred on it, as wide as
    a gate's window (the margins, the line's margin and the shaping kept), the segments kept
    clear by the search, so the line threads the frame straight. Other pass windows of the
    section inside the frame are dropped (a corner of the plan in the opening, pushed off a
    bar; a zone's window passes its flag to the exit face). Back through the gate the
    section starts at, the spline's furthest point past it is a window too (unless one is
    there): else the line turns inside the frame, a centimetre past the plane, and the drone,
    lagging its reference, never crosses (measured). The repairs alone put windows on the
    spline in the opening, pushed off the nearest bar, which is one side of it: the windows
    shrink to nothing and the repairs run out (measured: most in-flight re-solves of level 2
    failed there)."""
    times = _guide_sections(guide)
    shift = shaping_shift(a_max, o)
    added = False
    for s, pts in enumerate(sampled):
        own = {track.order[s]: "end"} if s < len(track.order) else {}
        if s > 0:
            own[track.order[s - 1]] = "start"
        n = len(pts)
        ts = np.linspace(times[s], times[s + 1], n)
        for gate in track.gates:
            for c in gate_crossings(pts, gate):
                i = c.segment
                if own.get(gate.id) == "end" and i >= (1 - OPENING_END) * n:
                    continue
                if own.get(gate.id) == "start" and i <= OPENING_END * n:
                    continue
                half = free_opening(gate, track.margins) / 2 - o.line_margin - shift
                half -= WINDOW_SLACK
                if half <= 0:
                    continue
                frame = np.asarray(gate.frame, dtype=float)
                n_dir = c.direction * frame[1]
                centre = np.asarray(gate.center, dtype=float)
                depth = _frame_depth(world, gate.id, centre, frame[1]) + o.line_margin
                room = _opening_room(gate, depth)
                mine = [q for q in waypoints if q.kind == rf.KIND_PASS and q.section == s]
                gone = [q for q in mine if not q.opening and room(q.pos)]
                zone = any(q.zone for q in gone)
                waypoints[:] = [q for q in waypoints if not any(q is g for g in gone)]
                if own.get(gate.id) == "start":
                    beyond = (pts[:i] - centre) @ -n_dir
                    j = int(np.argmax(beyond))
                    there = [q for q in mine if not q.opening and (q.pos - centre) @ -n_dir
                             > depth + APEX_BEYOND / 2]  # fmt: skip
                    if beyond[j] > depth + APEX_BEYOND and not there:
                        # just out of the frame, across the spline's turn at its apex
                        apex = centre - (depth + APEX_BEYOND) * n_dir
                        turn = guide.states(np.array([ts[j]]))[1][0]
                        _place(waypoints, s, apex, turn, world, keep,
                               CORNER_WINDOW).guide_t = float(ts[j])  # fmt: skip
                idx = next(k for k, q in enumerate(waypoints) if q.section == s
                           and q.kind in (rf.KIND_GATE, rf.KIND_END, rf.KIND_FREE))  # fmt: skip
                t_c = float(ts[i] + c.t * (ts[min(i + 1, n - 1)] - ts[i]))
                for face in (-depth, depth):  # in at one face of the frame, out at the other
                    w = _Waypoint(rf.KIND_PASS, centre + face * n_dir,
                                  np.array([frame[0], n_dir, frame[2]]), half, vel=n_dir,
                                  section=s, check=True, opening=True,
                                  guide_t=t_c + 1e-6 * face)  # fmt: skip
                    waypoints.insert(idx, w)
                    idx += 1
                w.zone = zone  # the exit face: the cap starts there
                added = True
    if added:
        order_passes(waypoints, guide)
        for k, w in enumerate(waypoints):
            if w.opening and k > 0:
                waypoints[k - 1].check = True


def _opening_room(gate, depth: float):
    """Is a point inside the room an opening's windows keep (the frame's depth, and the
    opening with OPENING_ROOM round it)?"""
    frame = np.asarray(gate.frame, dtype=float)
    centre = np.asarray(gate.center, dtype=float)
    reach = gate.kind.opening / 2 + OPENING_ROOM

    def inside(p) -> bool:
        local = frame @ (np.asarray(p, dtype=float) - centre)
        across = max(abs(local[0]), abs(local[2]))
        return abs(local[1]) <= depth + 0.5 * APEX_BEYOND and across < reach

    return inside


def _behind(gate: _Waypoint, p: np.ndarray) -> float:
    """Where p lies along the gate's crossing direction (> 0: past it)."""
    return float((np.asarray(p) - gate.pos) @ (gate.cross * gate.frame[1]))


def _place(waypoints, section, point, vel, world, keep, widest=MAX_WINDOW) -> _Waypoint:
    """A window at `point` across `vel`, inserted in section order along the line (and
    returned)."""
    n = np.asarray(vel, float) / max(float(np.linalg.norm(vel)), 1e-9)
    u = np.cross([0.0, 0.0, 1.0], n)
    u = u / np.linalg.norm(u) if np.linalg.norm(u) > 1e-6 else np.array([1.0, 0.0, 0.0])
    frame = np.array([u, n, np.cross(n, u)])
    clear = float(min_clearance(np.asarray(point, float)[None, :], world.parts)[0])
    half = min(widest, max(0.0, (clear - keep) / math.sqrt(2.0)))
    # just before the gate (or end) that closes the section: seeds come in path order
    idx = next(
        i
        for i, w in enumerate(waypoints)
        if w.section == section and w.kind in (rf.KIND_GATE, rf.KIND_END, rf.KIND_FREE)
    )
    w = _Waypoint(rf.KIND_PASS, np.asarray(point, float), frame, half,
                  vel=np.asarray(vel, float), section=section)  # fmt: skip
    waypoints.insert(idx, w)
    return w


def _insert(
    waypoints: list[_Waypoint],
    line: PointMassLine,
    t_pm: float,
    section: int,
    target: np.ndarray,
    guide: Trajectory,
    world: World,
    keep: float,
) -> bool:
    """A waypoint in the segment flown at t_pm (point-mass time): a window around the plan's
    spline point `point`, across its direction, as wide as the free space there allows
    (less `keep`), the crossing anywhere in it."""
    j = int(np.clip(np.searchsorted(line.times, t_pm, side="right") - 1, 0, len(line.T) - 1))
    added = [w.pos for w in waypoints if w.kind == rf.KIND_PASS and w.section == section]
    for w in waypoints:  # one near already (in this section: a track may pass here twice)
        gap = float(np.linalg.norm(w.pos - target))
        near = gap < min(MIN_WAYPOINT_GAP, NARROW_REACH + w.half)
        if w.kind == rf.KIND_PASS and w.section == section and near:
            if w.half >= 0.005:
                w.half *= 0.5
                w.dirty = True
                return True
    found = _guide_point(guide, section, target, added)
    if found is None:
        return False  # the repair does not converge
    point, vel = _pushed(found[0], target, world, keep, WINDOW_PUSH), found[1]
    n = np.asarray(vel, float) / max(float(np.linalg.norm(vel)), 1e-9)
    u = np.cross([0.0, 0.0, 1.0], n)
    u = u / np.linalg.norm(u) if np.linalg.norm(u) > 1e-6 else np.array([1.0, 0.0, 0.0])
    w_ = np.cross(n, u)
    clear = float(min_clearance(np.asarray(point, float)[None, :], world.parts)[0])
    half = max(0.0, (clear - keep) / math.sqrt(2.0))
    # start from the line as it flies there, moved into the window
    here, v_here, _ = _pm_states(line, np.array([t_pm]), np.array([t_pm]))
    frame = np.array([u, n, w_])
    local = frame @ (here[0] - np.asarray(point, float))
    offset = (float(np.clip(local[0], -half, half)), float(np.clip(local[2], -half, half)))
    at = _guide_ordered(waypoints, j + 1, section, found[2], guide)
    waypoints[at - 1].check = waypoints[at - 1].dirty = True
    waypoints.insert(
        at,
        _Waypoint(
            rf.KIND_PASS,
            np.asarray(point, float),
            frame,
            half,
            vel=v_here[0],
            offset=offset,
            section=section,
            check=True,
            guide_t=found[2],
        ),
    )
    return True


def _guide_time(w: _Waypoint, guide: Trajectory) -> float:
    """The guide's time at pass window `w`: its `guide_t`, else its nearest guide point's
    within its section (`racing_sensing.order_passes`' key)."""
    if w.guide_t is not None:
        return float(w.guide_t)
    b = _guide_sections(guide)
    s = int(min(max(w.section, 0), len(b) - 2))
    t = np.linspace(b[s], b[s + 1], 300)
    return float(t[int(np.argmin(np.linalg.norm(guide.states(t)[0] - w.pos, axis=1)))])


def _guide_ordered(waypoints, at: int, section: int, t: float, guide: Trajectory) -> int:
    """Where a repair's window at guide time `t` goes, from index `at` (after the segment it
    mends): moved past the section's pass windows on the wrong side of it, so the windows stay
    in the plan's order. The guide point nearest a cut may lie beyond a window already there
    (the points near that window are not taken): inserted before it, the line would fly out
    and back (measured on lsy level 2: a 6.3 s lap whose repairs ran out at gate 1)."""

    def passes(k: int) -> bool:
        return waypoints[k].kind == rf.KIND_PASS and waypoints[k].section == section

    while at > 1 and passes(at - 1) and _guide_time(waypoints[at - 1], guide) > t:
        at -= 1
    while at < len(waypoints) and passes(at) and _guide_time(waypoints[at], guide) < t:
        at += 1
    return at


def _missed_gates(pts, t, line: PointMassLine, shift: float, track) -> list[int]:
    """The gates of the order (their indices) the shaped line has no valid crossing of within
    0.3 s of its time on the line (the prefix `gates_passed` finds may take a later pass of a
    gate): all of them, so one repair round mends every one (measured: aer1217's order
    repeated to 32 gates missed 6 gates, mended one a round, 6 rounds of re-solve and
    verification); the last gate if each has one (the order fails otherwise)."""
    missed = []
    for k, (gid, tg) in enumerate(zip(track.order, line.gate_times() + shift, strict=True)):
        near = (t >= tg - 0.3) & (t <= tg + 0.3)
        idx = np.nonzero(near)[0]
        if len(idx) < 2 or not valid_crossings(pts[idx[0] : idx[-1] + 1], track.gate(gid)):
            missed.append(k)
    return missed or [len(track.order) - 1]


def _through_missed(waypoints, plan, k: int, keep: float) -> bool:
    """The k-th gate of the order was not crossed (a slow crossing the shaping smooths away,
    turning back inside the frame, or an approach from its far side): the plan's approach
    points of that gate become narrow windows before and after it, so the line comes in and
    goes on through straight. False if both are there already."""
    gate = [w for w in waypoints if w.kind == rf.KIND_GATE][k]
    entry, exit_ = (np.asarray(plan.waypoints[q], dtype=float) for q in plan.gate_segments[k])
    frame = np.array([gate.frame[0], gate.cross * gate.frame[1], gate.frame[2]])
    n = frame[1]
    added = False
    for point, after in ((exit_, True), (entry, False)):
        idx = next(q for q, w in enumerate(waypoints) if w is gate)
        q = idx + 1 if after else idx - 1
        near = waypoints[q] if 0 <= q < len(waypoints) else None
        if (
            near is not None
            and near.kind == rf.KIND_PASS
            and np.linalg.norm(near.pos - point) < 1e-9
        ):
            continue
        section = gate.section + 1 if after else gate.section
        waypoints.insert(idx + 1 if after else idx,
                         _Waypoint(rf.KIND_PASS, point, frame, min(gate.half, 0.05), vel=n * 1.0,
                                   section=section))  # fmt: skip
        added = True
    return added


def _skims_ground(pts: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Indices of a ground start's samples below GROUND_CLEAR above it and further than
    GROUND_REACH from it sideways (none for a start in the air)."""
    start = np.asarray(start, dtype=float)
    if start[2] > GROUND_CLEAR:
        return np.zeros(0, dtype=int)
    low = pts[:, 2] < start[2] + GROUND_CLEAR
    wide = np.linalg.norm(pts[:, :2] - start[:2], axis=1) > GROUND_REACH
    return np.nonzero(low & wide)[0]


@dataclass(frozen=True)
class Lift:
    """A ground start's climb before the line: straight up `CLIMB_M` from rest, at the full
    vertical acceleration (the speed limit permitting), so the line proper starts in the air,
    moving up, and nothing turns sideways near the ground. A search started on the ground
    trades the climb against the turn per axis and dashed sideways at 1.5 cm."""

    start: np.ndarray
    pos: np.ndarray  # where the searched line starts
    vel: np.ndarray  # at this velocity (straight up)
    T: float
    phases: np.ndarray  # (3, 5): x, y at rest; z accelerates, then coasts at the speed limit

    def before(self, line: PointMassLine) -> PointMassLine:
        """`line` (starting at `pos`, `vel`) with the climb in front of it."""
        return replace(
            line,
            P=np.vstack([self.start, line.P]),
            V=np.vstack([np.zeros(3), line.V]),
            T=np.concatenate([[self.T], line.T]),
            phases=np.concatenate([self.phases[None], line.phases]),
            kinds=np.concatenate([[rf.KIND_START], line.kinds]),
            sections=np.concatenate([[0], line.sections]),
        )


def ground_lift(start, world: World, v_max: float, a_max: float, o: RacingOptions) -> Lift | None:
    """The climb of a start on the ground (none in the air, or where the way up is blocked)."""
    start = np.asarray(start, dtype=float)
    top = start + np.array([0.0, 0.0, CLIMB_M])
    if start[2] > GROUND_CLEAR or world.segments_collide(start[None], top[None])[0]:
        return None
    lim = _limits(v_max, a_max, o, 1)
    a_up = rf.box_scale(0.0, 0.0, 1.0, a_max, lim.thrust, lim.tan_tilt)
    if a_up <= 0.0:
        return None
    v = min(math.sqrt(2.0 * a_up * CLIMB_M), 0.999 * v_max)
    t1 = v / a_up
    coast = max(0.0, (CLIMB_M - 0.5 * v * t1) / v)
    phases = np.zeros((3, 5))
    phases[:2, 1] = t1 + coast
    phases[2] = (a_up, t1, coast, 0.0, 0.0)
    return Lift(start, top, np.array([0.0, 0.0, v]), t1 + coast, phases)


def _grown_geometry(world: World, grow: float) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's geometry of `world`'s parts grown by `grow` (and its arena shrunk): what
    the search keeps its checked segments clear of."""
    boxes = [replace(p, half=p.half + grow) for p in world.parts if isinstance(p, BoxPart)]
    poles = [
        replace(p, radius=p.radius + grow, z_high=p.z_high + grow)
        for p in world.parts
        if isinstance(p, CylinderPart)
    ]
    return kernel.geometry(boxes, poles, world.arena_low + grow, world.arena_high - grow)


# ---- the whole line -------------------------------------------------------------------------


@dataclass(frozen=True)
class Shaped:
    """A point-mass line shaped and sampled for the checks: the shaped line, its time minus
    the point mass's (`shift`), the dense sample times and points (<= CHECK_SPACING apart) and
    the gate-to-gate sections' times on it."""

    poly: PPoly
    shift: float
    t: np.ndarray
    pts: np.ndarray
    sect_t: np.ndarray


@dataclass(frozen=True)
class LineChecks:
    """What the repair loop (and `_unstopped`) verifies every shaped line against, the same
    every round: the world (the analytic checker), the plan's spline (`guide`: the ground
    start, the homotopy) and its `guide_sections` (`sampled`), the track (the gates in order),
    a start in flight (`moving`: no ground to skim), the speed limit (the samples' spacing)
    and a ground start's climb."""

    world: World
    guide: Trajectory
    track: object
    sampled: list[np.ndarray]
    moving: bool
    v_max: float
    climb: Lift | None = None

    def shaped(self, line: PointMassLine, tau: float) -> Shaped:
        """`line` shaped (`_shaped`) and sampled every <= CHECK_SPACING."""
        poly, shift = _shaped(line, tau, self.moving, self.climb)
        top = float(np.linalg.norm(line.V, axis=1).max())
        t = dense_times(poly, max(top, self.v_max))
        sect_t = np.concatenate([[0.0], line.gate_times(), [line.times[-1]]]) + shift
        sect_t[0], sect_t[-1] = 0.0, poly.x[-1]
        return Shaped(poly, shift, t, poly(t), sect_t)


@dataclass(frozen=True)
class FastLine:
    traj: Trajectory
    point_mass: PointMassLine
    repairs: int
    cpu_s: float
    tau: float
    passes: tuple = ()  # (gate id, x, y, z) of its pass windows: a later re-solve's anchors


_COMPILED: list[bool] = []


def compile_kernels() -> None:
    """Compile (or load from the cache) the search's kernels once per process, on a two-segment
    problem, so no solve's time limit is spent compiling."""
    if _COMPILED:
        return
    wps = [
        _Waypoint(rf.KIND_START, np.zeros(3)),
        _Waypoint(rf.KIND_GATE, np.array([1.0, 0.0, 0.0]), np.eye(3)[[1, 0, 2]], 0.1, depth=0.05),
        _Waypoint(rf.KIND_END, np.array([2.0, 0.0, 0.0])),
    ]
    wps[0].check = wps[1].check = True
    box = BoxPart("box", np.array([1.0, 1.0, 0.0]), np.eye(3), np.full(3, 0.1))
    geo = kernel.geometry([box], [], np.full(3, -5.0), np.full(3, 5.0))
    line = solve_point_mass(wps, 2.0, 4.0, RacingOptions(grid_rounds=2), geo=geo)
    lim = _limits(2.0, 4.0, RacingOptions(), 1)
    use = np.ones(len(line.T), dtype=np.bool_)
    wp = _problem(wps, 0.05, geo)
    T, ph, _ = rf.retime(wp, lim, line.P, line.V, line.T, line.phases, use)
    off = np.array([w.offset for w in wps], dtype=float)
    rf.vector_descent(wp, lim, off, line.P, line.V, T, ph, use, 1)
    t, f1, fc = rf.vector_segment(line.P[0], line.V[0], line.P[1], line.V[1], float(line.T[0]),
                                  2.0, lim, 0.3, 16)  # fmt: skip
    rf.vector_phases(line.P[0], line.V[0], line.P[1], line.V[1], t, f1, fc, 2.0, lim)
    solve_point_mass(wps[:2] + [_Waypoint(rf.KIND_FREE, np.zeros(3))], 2.0, 4.0,
                     RacingOptions(grid_rounds=2), geo=geo)  # fmt: skip
    _COMPILED.append(True)


def fast_line(
    plan,
    world: World,
    v_max: float,
    a_max: float,
    options: RacingOptions,
    guide: Trajectory,
    start_vel: np.ndarray | None = None,
    seed_from=None,
) -> FastLine:
    """The verified, shaped point-mass line along `plan`, `guide` its spline (the homotopy and
    the repairs' waypoints). `start_vel`: the line starts in flight at `guide.start` with this
    velocity (a replan), its time 0 the start's. `seed_from` (`racing_warm.FlownLine`): the
    line being flown, which the search starts from (`planners.motion.racing_warm`)."""
    compile_kernels()
    cpu0 = time.process_time()
    o = options
    track = plan.track
    check_gates(
        track, v_max, a_max, o, world.arena_low + o.line_margin, world.arena_high - o.line_margin
    )
    waypoints = _waypoints(plan, world, guide, v_max, a_max, o, start_vel)
    climb = None if start_vel is not None else ground_lift(guide.start, world, v_max, a_max, o)
    if climb is not None:  # the search starts at the top of the climb, moving up
        waypoints[0].pos, waypoints[0].vel = climb.pos.copy(), climb.vel.copy()
    geo = _grown_geometry(world, o.line_margin + shaping_shift(a_max, o) + CHECK_GROW)
    moving = start_vel is not None
    tau = filter_window(a_max, o)
    keep = o.line_margin + shaping_shift(a_max, o) + CHECK_GROW  # the searched clearance
    _anchor_blocked(waypoints, plan, world, keep)
    if o.speed_zones:  # unseen gates' sensing zones: a window where the line enters each
        entries = zone_entries(guide, track.order, o.speed_zones, world.parts, keep)
        for section, point, vel in entries:
            _place(waypoints, section, point, vel, world, keep, CORNER_WINDOW).zone = True
    if o.anchors:  # an earlier line's pass windows (its repairs), in guide order
        for section, point, vel in anchor_entries(guide, track.order, o.anchors, waypoints):
            if float(min_clearance(point[None, :], world.parts)[0]) > keep:
                _place(waypoints, section, point, vel, world, keep, CORNER_WINDOW)
        order_passes(waypoints, guide)
    sampled = guide_sections(guide)  # the plan's spline per section (openings, homotopy)
    if o.openings:  # last: the windows placed so far inside an opening give way to it
        _through_openings(waypoints, guide, sampled, track, world, o, a_max, keep)
    checks = LineChecks(world, guide, track, sampled, moving, v_max, climb)
    frozen = None if seed_from is None else frozen_solve(waypoints, v_max, a_max, o, geo, seed_from)
    repairs = 0
    warm = False
    while True:
        apply_zones(waypoints, o.speed_zones)  # the caps of the segments as they now are
        if frozen is not None:  # the first line, searched where it changed only
            line, frozen = frozen, None
        elif warm:  # a repair: re-solved round what changed
            dirty = [k for k, w in enumerate(waypoints) if w.dirty]
            line = solve_windows(waypoints, dirty, v_max, a_max, o, tail_weight=o.tail_weight,
                                 geo=geo)  # fmt: skip
        else:
            line = solve_point_mass(waypoints, v_max, a_max, o, tail_weight=o.tail_weight,
                                    geo=geo)  # fmt: skip
        shaped = checks.shaped(line, tau)
        poly, shift, t, pts, sect_t = shaped.poly, shaped.shift, shaped.t, shaped.pts, shaped.sect_t
        t_pm = t - shift  # the searched line's time (the climb's is negative)
        bad = np.nonzero(world.segments_collide(pts[:-1], pts[1:]))[0]
        low = [] if moving else _skims_ground(pts, guide.start)
        fixes = []
        if len(low):  # a ground start turning before it has climbed: a window at the lift
            k = int(low[0])
            above = np.asarray(guide.start, float) + np.array([0.0, 0.0, 2 * GROUND_CLEAR])
            fixes.append((t_pm[k], 0, above, "skims the ground near ({:.3f}, {:.3f}, {:.3f})"
                          .format(*pts[k])))  # fmt: skip
        if len(bad):  # every cut, one repair per stretch (cuts 0.2 s apart are separate)
            last = -math.inf
            for k in bad:
                if t[k] - last < 0.2:
                    continue
                last = t[k]
                s = int(
                    np.clip(np.searchsorted(sect_t, t[k], side="right") - 1, 0, len(sect_t) - 2)
                )
                fixes.append(
                    (
                        t_pm[k],
                        s,
                        pts[k],
                        "cuts a part near ({:.3f}, {:.3f}, {:.3f})".format(*pts[k]),
                    )
                )
        elif not fixes:
            for s, i in homotopy_problems(pts, t, sect_t, guide, world, checks.sampled):
                pole = world.parts[i]
                k = int(np.argmin(np.linalg.norm(pts[:, :2] - pole.xy, axis=1)))
                target = np.array([*pole.xy, pts[k, 2]])
                fixes.append(
                    (t_pm[k], s, target, f"passes {world.parts[i].name} on the other side")
                )
        if not fixes:
            passed = gates_passed(pts, track)
            if passed == list(track.order):
                break
            order = list(track.order)
            why = f"passes gates {passed}, not {order}"
            missed = _missed_gates(pts, t, line, shift, track)
            # every missed gate at once: each repair is local (windows round its gate)
            added = [_through_missed(waypoints, plan, k, keep) for k in missed]
            if repairs >= o.repairs or not any(added):
                raise PlanningError(f"racing line: the line {why}")
            repairs += 1
            warm = True
            continue
        done = repairs >= o.repairs or time.process_time() - cpu0 > o.total_limit_s
        # latest first: an insert shifts the indices after it (`j` is the solved line's)
        for tm, s, target, _why in sorted(fixes[: o.fixes_per_round], key=lambda f: -f[0]):
            j = int(np.clip(np.searchsorted(line.times, tm, side="right") - 1, 0, len(line.T) - 1))
            if not waypoints[j].check and "cuts" in _why:  # first: the search keeps it clear
                waypoints[j].check = True
                waypoints[j].dirty = waypoints[j + 1].dirty = True
                continue
            done = done or not _insert(waypoints, line, tm, s, target, guide, world, keep)
        if done:
            where = " (in flight)" if moving else ""
            raise PlanningError(
                f"racing line{where}: the line {fixes[0][3]} after {repairs} repairs"
            )
        repairs += 1
        warm = True
    limits = (v_max, a_max, tau)
    if time.process_time() - cpu0 <= o.polish_limit_s:
        waypoints, line, poly, shift = _unstopped(
            waypoints, line, poly, shift, limits, o, geo, checks
        )
    if time.process_time() - cpu0 <= o.polish_limit_s:
        # the vector model on the line, and on it with its pinning windows slid where that
        # moved them: the faster of the two (a slide is judged on the box line)
        kept = (waypoints, line, poly, shift)
        slid = _slid(waypoints, line, poly, shift, limits, o, geo, checks, keep)
        tries = [kept] if slid[1] is line else [kept, slid]
        timed = [_vectored(*q, limits, o, geo, checks) for q in tries]
        best = min(timed, key=lambda q: q[1].gate_times()[-1] + q[3])
        waypoints, line, poly, shift = _halvings(*best, limits, o, geo, checks, world, keep)
    traj = _trajectory(poly, line, shift, world, track, v_max, a_max, o, guide.gain, repairs)
    flown = line if climb is None else climb.before(line)
    skip = [w for w in waypoints if w.zone or w.midway]
    passes = line_passes(waypoints, line.P, track.order, skip)
    return FastLine(traj, flown, repairs, time.process_time() - cpu0, tau, passes)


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


def _clean(line: PointMassLine, tau: float, checks: LineChecks) -> tuple[PPoly, float] | None:
    """The shaped line and its shift if it passes every check of the repair loop (no cut, a
    ground start that climbs first, the plan's side of every pole, the gates in order); None
    if not."""
    return _verified(line, tau, checks)[0]


def _verified(line: PointMassLine, tau: float, checks: LineChecks):
    """`_clean`, and where it fails: (the shaped line and its shift, or None; point-mass times
    where it fails: the cuts, the samples that skim the ground, a section that goes round a
    pole the other way (its ends), the gates missed)."""
    s = checks.shaped(line, tau)
    bad = np.nonzero(checks.world.segments_collide(s.pts[:-1], s.pts[1:]))[0]
    if len(bad):
        return None, s.t[bad] - s.shift
    low = np.zeros(0, dtype=int) if checks.moving else _skims_ground(s.pts, checks.guide.start)
    if len(low):
        return None, s.t[low] - s.shift
    wrong = homotopy_problems(s.pts, s.t, s.sect_t, checks.guide, checks.world, checks.sampled)
    if wrong:
        return None, np.array([s.sect_t[q] for i, _ in wrong for q in (i, i + 1)]) - s.shift
    if gates_passed(s.pts, checks.track) != list(checks.track.order):
        missed = _missed_gates(s.pts, s.t, line, s.shift, checks.track)
        return None, line.gate_times()[missed]
    return (s.poly, s.shift), np.zeros(0)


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
                clear = float(min_clearance(point[None, :], checks.world.parts)[0])
                w.pos, w.offset = point, (0.0, 0.0)
                w.half = min(SLIDE_WINDOW, max(0.0, (clear - keep) / math.sqrt(2.0)))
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
        n = vm[q] / max(float(np.linalg.norm(vm[q])), 1e-9)
        u = np.cross([0.0, 0.0, 1.0], n)
        u = u / np.linalg.norm(u) if np.linalg.norm(u) > 1e-6 else np.array([1.0, 0.0, 0.0])
        m.frame = np.array([u, n, np.cross(n, u)])
        clear = float(min_clearance(pm[q][None, :], world.parts)[0])
        m.half = min(MAX_WINDOW, max(0.0, (clear - keep) / math.sqrt(2.0)))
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


def _way_down(line: PointMassLine, world: World) -> float:
    """The clearance (m, < 0 inside a part's cover) of the column below the line's end, where
    a flight lands: dropping a stop changes where a free end brakes to rest, and must not bring
    that column nearer the parts (measured: lsy-level0's line then ended over gate 4's stand)."""
    end = line.P[-1]
    z = np.linspace(float(world.arena_low[2]), float(end[2]), 24)
    column = np.column_stack([np.full_like(z, end[0]), np.full_like(z, end[1]), z])
    return min_clearance(column, world.parts)[0]


def _trajectory(poly, line, shift, world, track, v_max, a_max, o, gain, repairs) -> Trajectory:
    duration = float(poly.x[-1])
    gate_times = tuple(float(g + shift) for g in line.gate_times())
    bounds = [0.0, *gate_times, duration]
    labels = [f"gate {g}" for g in track.order] + ["end"]
    pieces, spans = [], []
    for i, label in enumerate(labels):
        a, b = bounds[i], bounds[i + 1]
        pieces.append(Piece("leg", poly(np.linspace(a, b, 8)), f"to {label}"))
        spans.append((a, b))
    top = float(np.linalg.norm(line.V, axis=1).max())
    pts = poly(dense_times(poly, max(top, v_max)))
    curve = PathCurve(poly, tuple(pieces), tuple(spans), poly.x, poly(poly.x), np.zeros(0))
    limits = (v_max, a_max, gain)
    return as_trajectory(
        curve, duration, pts, world, track, limits, CHECK_SPACING, repairs, gate_times
    )


def racing_trajectory(
    plan,
    world: World,
    v_max: float = V_MAX,
    a_max: float = A_MAX,
    *,
    options: RacingOptions = RacingOptions(),  # noqa: B008 (frozen value)
    spline: Trajectory,
    refine: bool = False,
    point_mass: bool = False,
) -> tuple[Trajectory, RacingInfo]:
    """The racing line along `plan`'s homotopy and its record: the compiled line, or with
    `refine` the CasADi / IPOPT solve started from it (`planners.motion.racing_refine`). `spline` is
    the plan's spline under the same limits (the homotopy and the repairs' guide).
    `point_mass` (refine only) also solves the point-mass reference."""
    wall0, cpu0 = time.perf_counter(), time.process_time()
    if not getattr(plan, "solved", True):
        raise PlanningError("racing line: the plan is not solved; nothing to fly")
    for name, value in (
        ("v_max", v_max),
        ("a_max", a_max),
        ("jerk limit", options.jerk_limit(a_max)),
    ):
        if not value > 0:
            raise PlanningError(f"racing line: {name} must be positive, got {value}")
    guess, start = spline, "spline"  # what the refinement starts from
    try:
        fast = fast_line(plan, world, v_max, a_max, options, spline)
        if fast.traj.lap_duration >= spline.lap_duration:
            raise PlanningError(
                f"racing line: its lap {fast.traj.lap_duration:.3f} s is no faster than the "
                f"spline's {spline.lap_duration:.3f} s"
            )
        guess, start = fast.traj, "compiled line"
    except PlanningError:
        if not refine:  # with refine, the NLP starts from the spline instead, as it used to
            raise
    if refine:
        from planners.motion.racing_refine import refined_trajectory

        traj, info = refined_trajectory(
            plan, world, v_max, a_max, options=options, spline=guess, point_mass=point_mass
        )
        info = replace(
            info,
            solver="casadi/ipopt",
            initial_guess=start,
            total_time_s=time.perf_counter() - wall0,
            total_cpu_s=time.process_time() - cpu0,
        )
        return replace(traj, info=info.to_dict()), info
    pm = fast.point_mass
    info = RacingInfo(
        method=METHOD,
        status="solved",
        iterations=pm.sweeps,
        solve_time_s=time.perf_counter() - wall0,
        solve_cpu_s=fast.cpu_s,
        rounds=1,
        repairs=fast.repairs,
        nodes=len(pm.P),
        lap_s=fast.traj.lap_duration,
        point_mass_lap_s=pm.lap,
        point_mass_status="compiled point mass (before shaping): a reference, not a bound",
        ratio=fast.traj.lap_duration / pm.lap if pm.lap > 0 else None,
        bound_kind="reference",
        jerk_max=options.jerk_limit(a_max),
        initial_guess="spline",
        total_time_s=time.perf_counter() - wall0,
        total_cpu_s=time.process_time() - cpu0,
        filter_s=fast.tau,
        waypoints=len(pm.P),
    )
    return replace(fast.traj, info={**info.to_dict(), "passes": fast.passes}), info


def racing_rest(
    guide: Trajectory,
    waypoints: np.ndarray,
    gate_segments,
    known,
    gate_ids,
    world: World,
    start_vel: np.ndarray,
    options: RacingOptions | None = None,
    timed: bool = True,
    flown=None,
) -> Trajectory:
    """The racing line over the rest of a race from a state in flight (`planners.replan`):
    `guide` the replanned spline from the current position along `waypoints` (its gate rows
    `gate_segments`), through `gate_ids` of `known` in order; `PlanningError` if no line.
    `timed` False: no CPU limit (a flight with a fixed latency must not depend on the load).
    `flown` (`planners.motion.racing_warm.FlownLine`): the line being flown from this start,
    which the search starts from; None: a cold search."""
    from types import SimpleNamespace

    track = replace(known, order=tuple(gate_ids))
    segs = tuple(gate_segments)
    if segs and segs[-1][1] < len(waypoints) - 1 and known.goal is None:
        # a run-out past the last gate (lsy's clock, `planners.motion.racing_ground.run_out`):
        # the line stops at its end, which has a free way down; a free end brakes to rest
        # wherever the lap likes, and past a slow last gate that is over the gate's stand
        # (measured on lsy level 2: most re-solves through a zoned gate 4 stopped 0.13 m past
        # it, over its support, and were dropped for the spline)
        track = replace(track, goal=tuple(float(x) for x in np.asarray(waypoints)[-1]))
    rest = SimpleNamespace(
        track=track,
        waypoints=waypoints,
        gate_segments=tuple(gate_segments),
        solved=True,
    )
    o = replace(options or RacingOptions(), **IN_FLIGHT)
    if timed:  # the polish is begun only while the line can still be made by the deadline
        o = replace(o, polish_limit_s=POLISH_IN_FLIGHT_S)
    else:  # bounded by its repairs alone: the same line on any machine
        o = replace(o, total_limit_s=math.inf)
    try:
        fast = fast_line(rest, world, guide.v_max, guide.a_max, o, guide, start_vel=start_vel,
                         seed_from=flown)  # fmt: skip
    except PlanningError:
        if flown is None:
            raise
        # a line started from the flown one that fails its repairs: the cold search's turn
        fast = fast_line(rest, world, guide.v_max, guide.a_max, o, guide, start_vel=start_vel)
    info = RacingInfo(
        method=METHOD,
        status="solved (in flight)",
        iterations=fast.point_mass.sweeps,
        solve_time_s=fast.cpu_s,
        solve_cpu_s=fast.cpu_s,
        rounds=1,
        repairs=fast.repairs,
        nodes=len(fast.point_mass.P),
        lap_s=fast.traj.lap_duration,
        point_mass_lap_s=fast.point_mass.lap,
        filter_s=fast.tau,
    )
    return replace(fast.traj, info={**info.to_dict(), "passes": fast.passes})
