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

This module is the driver (the repair loop, the line's record, the re-solve in flight); each
stage has its own: `racing_point_mass` (the waypoints and the search), `racing_windows` (where
added waypoints go), `racing_shaping` (the filter, a start's virtual past, a ground start's
climb), `racing_checks` (the verification and where it fails), `racing_polish` (what only
shortens a verified line), `racing_warm` (a re-solve seeded from the line flown).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from collision import kernel
from collision.gates import gates_passed
from collision.shapes import BoxPart
from collision.world import World
from planners.errors import PlanningError
from planners.motion import racing_fast as rf
from planners.motion.clearance import min_clearance, nearest_approach
from planners.motion.curve import Trajectory
from planners.motion.racing_checks import (
    CHECK_GROW,
    CHECK_SPACING,
    LineChecks,
    _grown_geometry,
    _missed_gates,
    _skims_ground,
    dense_times,
    guide_sections,
    homotopy_problems,
)
from planners.motion.racing_point_mass import (
    PointMassLine,
    _limits,
    _problem,
    _Waypoint,
    _waypoints,
    check_gates,
    filter_window,
    frozen_solve,
    shaping_shift,
    solve_point_mass,
    solve_windows,
)
from planners.motion.racing_polish import _halvings, _slid, _unstopped, _vectored
from planners.motion.racing_sensing import (
    BRAKE_SHARE,
    anchor_entries,
    apply_zones,
    line_passes,
    order_passes,
    zone_entries,
)
from planners.motion.racing_shaping import GROUND_CLEAR, ground_lift
from planners.motion.racing_trajectory import as_trajectory
from planners.motion.racing_types import METHOD, RacingInfo, RacingOptions
from planners.motion.racing_windows import (
    CORNER_WINDOW,
    _anchor_blocked,
    _insert,
    _place,
    _through_missed,
    _through_openings,
)
from planners.motion.settings import A_MAX, V_MAX
from planners.motion.spline import PathCurve, Piece

# a re-solve in flight: 4 repairs; 4 rounds of the search, each repair re-solving 3 waypoints
# round it in 2 rounds (a late line is one that needs a repair). On 202 re-solves captured in
# level-2 flights, with no deadline, their laps are 1.9 % longer on average than with 8 rounds
# and repairs of 5 waypoints in 6, for 0.47x the CPU; 100 level-2 trials under the measured
# latency: 111 -> 163 of the 202 made within 50 ms with 3 rounds per repair, and 2 rounds: 97 of
# 100 at 5.129 s, 352 replans flying the line (3 rounds: 96 and 95, 5.205 / 5.345 s, 314 / 274).
# Under a deadline (`racing_rest`'s `deadline_s`: the replan's wait) 0.2 s of CPU at most, and a
# polish stage begun only where it is expected to end by the deadline. One round of halved
# segments (its own stage, last): level 2 under a fixed 0.05 s, 98 of 100 at 4.656 -> 4.578 s
# (47 re-solves captured from 8 flights: laps 3.26 -> 3.19 s with four gates to go, 2.99 ->
# 2.86 s with three). All four stops dropped as well: 95 of 100 at 4.501 s, but under the
# measured latency 93 of 100 at 4.760 s (its CPU makes more lines late), so one stop.
IN_FLIGHT = {"repairs": 4, "grid_rounds": 4, "total_limit_s": 0.2, "unstops": 1, "openings": True,
             "slides": 0, "halvings": 1, "repair_reach": 3, "warm_rounds": 2}  # fmt: skip
# what a polish stage costs, as a share of the verified line's wall time (from the solve's start
# to its first polish; p90 of 47 re-solves captured from 8 level-2 flights: dropping a stop
# 0.47, the vector model 0.61, again with long segments halved 1.12; median 0.31, 0.45, 0.81),
# so a stage begun is done by the deadline
UNSTOP_SHARE = 0.5
VECTOR_SHARE = 0.65
HALVE_SHARE = 1.15
# where the vector stage does not fit by the deadline, its first sweeps may: the line flown at the
# deadline has them, the polish after it the whole stage (on those 47 re-solves, four gates to go:
# 2 sweeps take 0.45 s off the lap in 6.8 ms, 8 sweeps 0.58 s in 16 ms, none 0.20 s in 5 ms)
QUICK_DESCENTS = 2
QUICK_SHARE = 0.3
DEADLINE_MARGIN_S = 0.003  # s of a deadline kept for what follows the line (record, checks)


@dataclass(frozen=True)
class FastLine:
    traj: Trajectory
    point_mass: PointMassLine
    repairs: int
    cpu_s: float
    tau: float
    passes: tuple = ()  # (gate id, x, y, z) of its pass windows: a later re-solve's anchors
    # the polish stages a deadline left out, run now: the polished FastLine (None: none left)
    finish: Callable[[], FastLine] | None = None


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
    nearest_approach(np.zeros((1, 3)), [box])  # the line's record (`as_trajectory`)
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
    wall0 = time.perf_counter()  # the polish's deadline is the replan's wait: wall time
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
        brake = BRAKE_SHARE * a_max
        for section, point, vel in zone_entries(
            guide, track.order, o.speed_zones, world.parts, keep, brake
        ):
            if point is None:  # too near to brake for: the zone starts at the start
                waypoints[0].zone = True
                continue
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
                                 geo=geo, reach=o.repair_reach)  # fmt: skip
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
    shares = {"unstop": UNSTOP_SHARE, "vector": VECTOR_SHARE, "halve": HALVE_SHARE,
              "quick": QUICK_SHARE}  # fmt: skip
    verified_s = time.perf_counter() - wall0  # the scale of what a polish stage takes

    def fits(stage: str) -> bool:  # a polish stage expected to end by `polish_limit_s`
        return time.perf_counter() - wall0 + shares[stage] * verified_s <= o.polish_limit_s

    def polish(stage: str, state: tuple) -> tuple:
        if stage == "unstop":
            return _unstopped(*state, limits, o, geo, checks)
        if stage == "halve":
            return _halvings(*state, limits, o, geo, checks, world, keep)
        if stage == "quick":
            return _vectored(*state, limits, replace(o, descents=QUICK_DESCENTS), geo, checks)
        # the vector model on the line, and on it with its pinning windows slid where that
        # moved them: the faster of the two (a slide is judged on the box line)
        slid = _slid(*state, limits, o, geo, checks, keep)
        tries = [state] if slid[1] is state[1] else [state, slid]
        timed = [_vectored(*q, limits, o, geo, checks) for q in tries]
        return min(timed, key=lambda q: q[1].gate_times()[-1] + q[3])

    def done(state: tuple, c_start: float, c_base: float = 0.0) -> FastLine:
        waypoints, line, poly, shift = state
        traj = _trajectory(poly, line, shift, world, track, v_max, a_max, o, guide.gain, repairs)
        flown = line if climb is None else climb.before(line)
        skip = [w for w in waypoints if w.zone or w.midway]
        passes = line_passes(waypoints, line.P, track.order, skip)
        cpu_s = c_base + time.process_time() - c_start
        return FastLine(traj, flown, repairs, cpu_s, tau, passes)

    state = (waypoints, line, poly, shift)
    stages = ["unstop", "vector"] + (["halve"] if o.halvings > 0 else [])
    while stages and fits(stages[0]):
        state = polish(stages.pop(0), state)
    flown_now = state  # the stages in order that fit; then the vector model, whole or quick,
    if "vector" in stages:  # where it still fits (it takes the most off the lap for its time)
        quick = next((q for q in ("vector", "quick") if fits(q)), None)
        flown_now = state if quick is None else polish(quick, state)
    first = done(flown_now, cpu0)
    if not stages:
        return first

    def finish() -> FastLine:
        """The stages the deadline left out, in order, run after the line was delivered: the
        line made without a deadline."""
        c0 = time.process_time()
        polished = state
        for stage in stages:
            polished = polish(stage, polished)
        return done(polished, c0, first.cpu_s)

    return replace(first, finish=finish)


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
    deadline_s: float | None = None,
    flown=None,
) -> tuple[Trajectory, Callable[[], Trajectory] | None]:
    """(line, finish): the racing line over the rest of a race from a state in flight
    (`planners.replan`): `guide` the replanned spline from the current position along
    `waypoints` (its gate rows `gate_segments`), through `gate_ids` of `known` in order;
    `PlanningError` if no line.
    `deadline_s`: the seconds the replan waits for the line (its polish is begun only where
    it is expected to be done by then, less `DEADLINE_MARGIN_S` for the replan's own checks);
    None: no CPU limit (a flight with a fixed latency must not depend on the load).
    `flown` (`planners.motion.racing_warm.FlownLine`): the line being flown from this start,
    which the search starts from; None: a cold search.

    The polish stages the deadline left out come as a call that runs them and gives the
    polished line (None: none left): a flight computer delivers the line at the deadline and
    goes on polishing it, and the polished line takes over when it is done."""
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
    if deadline_s is not None:  # the polish begun only where the line is still made in time
        o = replace(o, polish_limit_s=deadline_s - DEADLINE_MARGIN_S)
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

    def finish() -> Trajectory:
        return _rest_trajectory(fast.finish())

    return _rest_trajectory(fast), (finish if fast.finish is not None else None)


def _rest_trajectory(fast: FastLine) -> Trajectory:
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
