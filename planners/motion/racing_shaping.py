"""The point-mass line as a polynomial and its shaping: the box filter of width tau that
makes its jerk bounded while every convex limit still holds, a start at rest's virtual
past (`start_history`) and a ground start's climb (`Lift`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import CubicHermiteSpline, PPoly

from collision.world import World
from planners.motion import racing_fast as rf
from planners.motion.racing_point_mass import PointMassLine, _limits
from planners.motion.racing_types import RacingOptions

# A ground start (lsy's clock) climbs before it turns: below GROUND_CLEAR above the start the
# line keeps within GROUND_REACH of it sideways, else the drone, leaning into the turn, touches
# the ground (measured on lsy level 2: the line dashed sideways at 1.5 cm and crashed)
GROUND_CLEAR = 0.05  # m
GROUND_REACH = 0.03  # m
CLIMB_M = GROUND_CLEAR  # m a ground start's point mass climbs straight up before the search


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
