"""The racing line's point-mass problem and its search (`planners.motion.racing_fast`):
the waypoints (start, gates' shrunk openings, windows, end), the limits, the graph search
over their velocities and crossing points, and a repair's local re-solve round what
changed (`solve_windows`)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from collision.gates import (
    free_opening,
    gate_inflation,
)
from collision.shapes import BoxPart
from collision.world import World
from planners.errors import PlanningError
from planners.motion import racing_fast as rf
from planners.motion.curve import Trajectory
from planners.motion.racing_types import RacingOptions, UnflyableGate
from planners.motion.racing_warm import FROZEN_REACH, SEEDED_ROUNDS, flown_crossings

GRAVITY = rf.GRAVITY


CHECK_STEP = 0.04  # m between the samples of a segment the search keeps clear


WINDOW_SLACK = 0.008  # m a window keeps inside that clearance (its edge would touch)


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
