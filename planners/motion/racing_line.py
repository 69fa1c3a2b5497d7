"""The racing line (`--trajectory time-optimal`): a compiled minimum-time line, verified.

1. Point mass (`planners.motion.racing_fast`, compiled): per-axis bang-bang segments from the start
   through a crossing point inside every gate's shrunk opening (crossing along the plan's
   direction, at least `min_gate_speed`) to the end, the crossings, velocities and per-axis
   limit shares found by a compass search. Every instant keeps |v| <= v_max, |a| <= a_max and
   the thrust and lean limits (boxes inside those sets).
2. Shaped: the acceleration is averaged over a window tau = 2 a_max / jerk_max (a box filter of
   the position). An average of points of a convex set stays in it, so speed, acceleration,
   thrust and lean limits still hold; a jump of at most 2 a_max across the window makes the jerk
   at most jerk_max; and the position moves at most a_max tau^2 / 24 (1.3 cm at 8 m/s^2,
   80 m/s^3), which the openings are shrunk by. The line stays exact: a piecewise cubic.
3. Verified every <= 1 cm by the analytic checker (`World.segments_collide`), the gates passed
   in order, and the plan's side of every pole (the winding of the line against the plan's
   spline around each pole, gate to gate, is zero). Where it cuts a part or goes round a pole
   the other way, a waypoint on the plan's verified spline is added there and the line solved
   again (`repairs` times at most), else `PlanningError` says where.

Limits the line cannot meet at all (an opening closed by the margins, a gate outside the
arena, a crossing speed at the speed limit) are `UnflyableGate` naming the gate: a flight
error, never a fallback. Every solve is bounded: `sweeps` of the search and `time_limit_s` of
CPU per solve.

`--refine` goes on with the CasADi / IPOPT program (`planners.motion.racing_refine`) from this line.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.interpolate import CubicHermiteSpline, PPoly

from collision.gates import free_opening, gate_inflation, gates_passed
from collision.shapes import BoxPart, CylinderPart
from collision.world import World
from planners.errors import PlanningError
from planners.motion import racing_fast as rf
from planners.motion.clearance import min_clearance, part_distances
from planners.motion.corridor import nearest_points
from planners.motion.curve import Trajectory
from planners.motion.racing_trajectory import as_trajectory
from planners.motion.racing_types import METHOD, RacingInfo, RacingOptions, UnflyableGate
from planners.motion.settings import A_MAX, V_MAX
from planners.motion.spline import PathCurve, Piece

GRAVITY = rf.GRAVITY
CHECK_SPACING = 0.01  # m: dense samples at most this far apart (at the line's top speed)
WINDOW_PUSH = 0.12  # m beyond the margins a repair's window is moved out from the part
SEED_SPACING = 1.5  # m between the windows seeded along a section's spline
MAX_WINDOW = 0.4  # m: half-width of a window at most
IN_FLIGHT = {"repairs": 2, "sweeps": 150, "total_limit_s": 0.2}  # a replan's line: bounded
MIN_WAYPOINT_GAP = 0.25  # m: a repair nearer an added waypoint narrows it instead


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


def _limits(v_max: float, a_max: float, o: RacingOptions, soft: float = 0.0) -> np.ndarray:
    thrust = o.thrust_accel_max or 0.0
    tan_tilt = math.tan(o.max_tilt) if o.max_tilt is not None else 0.0
    return np.array([a_max, v_max, thrust, tan_tilt, soft])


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
        half = free_opening(gate, track.margins) / 2 - o.line_margin - shift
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
        half = free_opening(gate, track.margins) / 2 - o.line_margin - shift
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


def solve_point_mass(
    waypoints: list[_Waypoint],
    v_max: float,
    a_max: float,
    o: RacingOptions,
    *,
    tail_weight: float = 0.05,
    warm: np.ndarray | None = None,
) -> tuple[PointMassLine, np.ndarray]:
    """The compass search over the crossings, velocities and limit shares; (line, x)."""
    cpu0 = time.process_time()
    lim = _limits(v_max, a_max, o)
    n = len(waypoints)
    kind = np.array([w.kind for w in waypoints], dtype=np.int64)
    pos0 = np.array([w.pos for w in waypoints], dtype=float)
    frame = np.array([w.frame for w in waypoints], dtype=float)
    half = np.array([(w.half, w.depth) for w in waypoints], dtype=float)
    cross = np.array([w.cross for w in waypoints], dtype=float)
    vfix = np.array([w.vel if w.kind == rf.KIND_START else np.zeros(3) for w in waypoints])
    var = np.zeros(n, dtype=np.int64)
    x0, lo, hi, step, dlo, dhi = [], [], [], [], [], []

    def add(value, low, high, st, a, b):
        x0.append(value)
        lo.append(low)
        hi.append(high)
        step.append(st)
        dlo.append(a)
        dhi.append(b)

    for k, w in enumerate(waypoints):
        var[k] = len(x0)
        seg_lo, seg_hi = max(0, k - 1), min(n - 2, k)
        if w.kind == rf.KIND_GATE:  # entry / exit offsets (u, then w), normal speed
            local = w.frame @ w.vel
            sn = max(float(w.cross * local[1]), o.min_gate_speed)
            for off, lat in ((w.offset[0], local[0]), (w.offset[1], local[2])):
                r = float(np.clip(lat / sn * w.depth, -w.half, w.half))
                for value in (off - r, off + r):
                    add(float(np.clip(value, -w.half, w.half)), -w.half, w.half,
                        0.3 * w.half, seg_lo, seg_hi)  # fmt: skip
            add(sn, o.min_gate_speed, v_max, 0.3, seg_lo, seg_hi)
        if w.kind == rf.KIND_PASS:
            if w.half > 0:
                add(w.offset[0], -w.half, w.half, 0.3 * w.half, seg_lo, seg_hi)
                add(w.offset[1], -w.half, w.half, 0.3 * w.half, seg_lo, seg_hi)
            for i in range(3):
                add(float(w.vel[i]), -v_max, v_max, 0.3, seg_lo, seg_hi)
    svar = np.zeros(n - 1, dtype=np.int64)
    for j in range(n - 1):
        svar[j] = len(x0)
        chord = np.abs(waypoints[j + 1].pos - waypoints[j].pos)
        for step_, share in ((0.15, chord), (0.0, chord)):  # the second pair is unused
            u = np.maximum(share / max(float(np.linalg.norm(share)), 1e-9), o.split_floor)
            u /= np.linalg.norm(u)
            theta = math.atan2(u[1], u[0])
            phi = math.asin(min(1.0, u[2]))
            a, b = max(0, j - 1), min(n - 2, j + 1)
            add(min(max(theta, rf.ANGLE_LO), rf.ANGLE_HI), rf.ANGLE_LO, rf.ANGLE_HI, step_, a, b)
            add(min(max(phi, rf.ANGLE_LO), rf.ANGLE_HI), rf.ANGLE_LO, rf.ANGLE_HI, step_, a, b)
    x = np.array(x0, dtype=float) if warm is None or len(warm) != len(x0) else warm.copy()
    lo_a, hi_a = np.array(lo), np.array(hi)
    step0 = np.array(step)
    dlo_a, dhi_a = np.array(dlo, dtype=np.int64), np.array(dhi, dtype=np.int64)
    weight = np.ones(n - 1)
    if kind[-1] in (rf.KIND_END, rf.KIND_FREE):
        weight[-1] = tail_weight
    sweeps = 0
    started = None  # the clock starts after the first chunk (which may include the compile)
    for r, soft in enumerate(o.softness):
        st = step0 * (0.5**r)
        lim[4] = soft
        budget = sweeps + o.sweeps // len(o.softness)
        while sweeps < budget:
            chunk = min(25, budget - sweeps)
            done = rf.search(
                x, lo_a, hi_a, st, dlo_a, dhi_a, kind, var, svar, pos0, frame, half, cross,
                vfix, lim, o.min_gate_speed, weight, chunk, o.search_tol,
            )  # fmt: skip
            sweeps += done
            started = time.process_time() if started is None else started
            if done < chunk or time.process_time() - started > o.time_limit_s:
                break
        if started is not None and time.process_time() - started > o.time_limit_s:
            break
    lim[4] = 0.0
    P, Vel, T, ph, ok = rf.profiles(
        x, kind, var, svar, pos0, frame, half, cross, vfix, lim, o.min_gate_speed
    )
    if not ok or not np.all(np.isfinite(T)):
        raise PlanningError("racing line: an axis could not be re-timed to its segment")
    line = PointMassLine(
        P,
        Vel,
        T,
        ph,
        kind,
        np.array([w.section for w in waypoints]),
        sweeps,
        time.process_time() - cpu0,
    )
    short = _crossing_shortfall(line, waypoints, o.min_gate_speed)
    if short:
        raise PlanningError(f"racing line: {short}")
    return line, x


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
    (cubic between the switch times shifted by +-tau/2); its time 0 is the point mass's
    -tau/2 (the start at rest), or 0 for a start in flight (extended back at its velocity)."""
    q = point_mass_poly(line)
    h = 0.5 * tau
    x = q.x
    p_end = q(x[-1])
    # before the start: at rest (or flying on at the start velocity); after the end: at rest
    v0 = line.V[0] if moving_start else np.zeros(3)
    pre = np.zeros((3, 1, 3))
    pre[1, 0], pre[2, 0] = v0, line.P[0] - v0 * tau
    post = np.zeros((3, 1, 3))
    post[2, 0] = p_end
    ext = PPoly(
        np.concatenate([pre, q.c, post], axis=1), np.concatenate([[x[0] - tau], x, [x[-1] + tau]])
    )
    anti = ext.antiderivative()
    lo, hi = x[0] - h, x[-1] + h
    grid = np.unique(np.concatenate([x - h, x + h]))
    grid = grid[(grid >= lo - 1e-12) & (grid <= hi + 1e-12)]
    grid = np.unique(np.clip(grid, lo, hi))
    grid = grid[np.concatenate([[True], np.diff(grid) > 1e-12])]
    val = (anti(grid + h) - anti(grid - h)) / tau
    der = (ext(grid + h) - ext(grid - h)) / tau
    shift = 0.0 if moving_start else h
    if moving_start:  # time 0 is the start: drop what lies before it
        keep = grid >= 0.0
        val, der, grid = val[keep], der[keep], grid[keep]
    return CubicHermiteSpline(grid + shift, val, der)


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


def homotopy_problems(
    pts: np.ndarray, t: np.ndarray, section_times: np.ndarray, guide: Trajectory, world: World
) -> list[tuple[int, int]]:
    """(section, pole index) where the line goes round a pole on the other side from the
    plan's spline (the loop line-then-spline-backwards winds round it)."""
    bounds = _guide_sections(guide)
    poles = [(i, p) for i, p in enumerate(world.parts) if isinstance(p, CylinderPart)]
    out = []
    for s in range(len(section_times) - 1):
        m = (t >= section_times[s]) & (t <= section_times[s + 1])
        if m.sum() < 2:
            continue
        gt = np.linspace(bounds[s], bounds[s + 1], 200)
        g = guide.states(gt)[0]
        loop = np.concatenate([pts[m], g[::-1]])
        z_low = min(float(pts[m][:, 2].min()), float(g[:, 2].min()))
        for i, pole in poles:
            if z_low > pole.z_high:  # both fly over it
                continue
            if abs(_winding(loop, np.asarray(pole.xy))) > 0.5:
                out.append((s, i))
    return out


def _guide_point(
    guide: Trajectory, section: int, target: np.ndarray, avoid: list[np.ndarray] = ()
) -> tuple[np.ndarray, np.ndarray] | None:
    """The plan's spline point (and velocity) nearest `target` within a section, at least
    MIN_WAYPOINT_GAP / 2 from every point of `avoid`; None if there is none."""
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
    return p[k], v[k]


def _pushed(point: np.ndarray, target: np.ndarray, world: World, keep: float) -> np.ndarray:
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
    for extra in (WINDOW_PUSH, 0.66 * WINDOW_PUSH, 0.33 * WINDOW_PUSH):
        c = q + out * (keep + extra)
        if float(np.linalg.norm(c - q)) <= float(np.linalg.norm(point - q)):
            break  # the spline is already further out
        if float(part_distances(c[None, :], world.parts).min()) >= keep + 0.5 * extra:
            return c
    return point


def _seed_section(waypoints, line, section: int, guide: Trajectory, world: World, keep: float):
    """Windows every SEED_SPACING m along the plan's spline in `section` (clear of its gates
    by half that): the corridor the line keeps to, the anchor's waypoints along the path."""
    b = _guide_sections(guide)
    t = np.linspace(b[section], b[section + 1], 400)
    p, v, _ = guide.states(t)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    n = int(s[-1] // SEED_SPACING)
    if n < 1:
        return
    marks = np.linspace(0.0, s[-1], n + 2)[1:-1]
    for m in marks:
        if m < 0.5 * SEED_SPACING or s[-1] - m < 0.5 * SEED_SPACING:
            continue
        k = int(np.searchsorted(s, m))
        _place(waypoints, line, section, p[k], v[k], world, keep)


def _place(waypoints, line, section, point, vel, world, keep):
    """A window at `point` across `vel`, inserted in section order along the line."""
    n = np.asarray(vel, float) / max(float(np.linalg.norm(vel)), 1e-9)
    u = np.cross([0.0, 0.0, 1.0], n)
    u = u / np.linalg.norm(u) if np.linalg.norm(u) > 1e-6 else np.array([1.0, 0.0, 0.0])
    frame = np.array([u, n, np.cross(n, u)])
    clear = float(min_clearance(np.asarray(point, float)[None, :], world.parts)[0])
    half = min(MAX_WINDOW, max(0.0, (clear - keep) / math.sqrt(2.0)))
    # just before the gate (or end) that closes the section: seeds come in path order
    idx = next(
        i
        for i, w in enumerate(waypoints)
        if w.section == section and w.kind in (rf.KIND_GATE, rf.KIND_END, rf.KIND_FREE)
    )
    waypoints.insert(
        idx,
        _Waypoint(rf.KIND_PASS, np.asarray(point, float), frame, half, vel=np.asarray(vel, float),
                  section=section),
    )  # fmt: skip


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
    for w in waypoints:  # one near already: narrow it towards the plan's spline
        if w.kind == rf.KIND_PASS and np.linalg.norm(w.pos - target) < MIN_WAYPOINT_GAP:
            if w.half >= 0.005:
                w.half *= 0.5
                return True
    found = _guide_point(guide, section, target, added)
    if found is None:
        return False  # the repair does not converge
    point, vel = _pushed(found[0], target, world, keep), found[1]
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
    waypoints.insert(
        j + 1,
        _Waypoint(
            rf.KIND_PASS,
            np.asarray(point, float),
            frame,
            half,
            vel=v_here[0],
            offset=offset,
            section=section,
        ),
    )
    return True


# ---- the whole line -------------------------------------------------------------------------


@dataclass(frozen=True)
class FastLine:
    traj: Trajectory
    point_mass: PointMassLine
    repairs: int
    cpu_s: float
    tau: float


def fast_line(
    plan,
    world: World,
    v_max: float,
    a_max: float,
    options: RacingOptions,
    guide: Trajectory,
    start_vel: np.ndarray | None = None,
) -> FastLine:
    """The verified, shaped point-mass line along `plan`, `guide` its spline (the homotopy and
    the repairs' waypoints). `start_vel`: the line starts in flight at `guide.start` with this
    velocity (a replan), its time 0 the start's."""
    cpu0 = time.process_time()
    o = options
    track = plan.track
    check_gates(
        track, v_max, a_max, o, world.arena_low + o.line_margin, world.arena_high - o.line_margin
    )
    waypoints = _waypoints(plan, world, guide, v_max, a_max, o, start_vel)
    moving = start_vel is not None
    shift = 0.0 if moving else 0.5 * filter_window(a_max, o)
    tau = filter_window(a_max, o)
    keep = o.line_margin + shaping_shift(a_max, o)
    repairs = 0
    warm = None
    while True:
        line, warm = solve_point_mass(
            waypoints, v_max, a_max, o, tail_weight=o.tail_weight, warm=warm
        )
        poly = shaped_poly(line, tau, moving)
        top = float(np.linalg.norm(line.V, axis=1).max())
        t = dense_times(poly, max(top, v_max))
        pts = poly(t)
        t_pm = t - shift
        sect_t = np.concatenate([[0.0], line.gate_times(), [line.times[-1]]]) + shift
        sect_t[0], sect_t[-1] = 0.0, poly.x[-1]
        bad = np.nonzero(world.segments_collide(pts[:-1], pts[1:]))[0]
        fixes = []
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
        else:
            for s, i in homotopy_problems(pts, t, sect_t, guide, world):
                pole = world.parts[i]
                k = int(np.argmin(np.linalg.norm(pts[:, :2] - pole.xy, axis=1)))
                target = np.array([*pole.xy, pts[k, 2]])
                fixes.append(
                    (t_pm[k], s, target, f"passes {world.parts[i].name} on the other side")
                )
        if not fixes:
            passed = gates_passed(pts, track)
            if passed != list(track.order):
                order = list(track.order)
                raise PlanningError(f"racing line: the line passes gates {passed}, not {order}")
            break
        done = repairs >= o.repairs or time.process_time() - cpu0 > o.total_limit_s
        for tm, s, target, _why in fixes[: o.fixes_per_round]:
            done = done or not _insert(waypoints, line, tm, s, target, guide, world, keep)
        if done:
            where = " (in flight)" if moving else ""
            raise PlanningError(
                f"racing line{where}: the line {fixes[0][3]} after {repairs} repairs"
            )
        repairs += 1
        warm = None
    traj = _trajectory(poly, line, shift, world, track, v_max, a_max, o, guide.gain, repairs)
    return FastLine(traj, line, repairs, time.process_time() - cpu0, tau)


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
    return replace(fast.traj, info=info.to_dict()), info


def racing_rest(
    guide: Trajectory,
    waypoints: np.ndarray,
    gate_segments,
    known,
    gate_ids,
    world: World,
    start_vel: np.ndarray,
    options: RacingOptions | None = None,
) -> Trajectory:
    """The racing line over the rest of a race from a state in flight (`planners.replan`):
    `guide` the replanned spline from the current position along `waypoints` (its gate rows
    `gate_segments`), through `gate_ids` of `known` in order; `PlanningError` if no line."""
    from types import SimpleNamespace

    rest = SimpleNamespace(
        track=replace(known, order=tuple(gate_ids)),
        waypoints=waypoints,
        gate_segments=tuple(gate_segments),
        solved=True,
    )
    o = replace(options or RacingOptions(), **IN_FLIGHT)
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
    return replace(fast.traj, info=info.to_dict())
