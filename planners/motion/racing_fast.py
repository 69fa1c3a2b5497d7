"""The compiled point-mass racing line: per-axis bang-bang segments between waypoints.

The idea is Romero, Penicka and Scaramuzza's ("Time-Optimal Online Replanning for Agile
Quadrotor Flight", RA-L 2022; Penicka and Scaramuzza's velocity search graph in
uzh-rpg/sb_min_time_quadrotor_planning): between consecutive waypoints (the start, each gate's
crossing point, points anchored on the plan's path, the end) every axis flies its own
time-optimal double-integrator profile (accelerate, coast at the speed limit, brake: closed
form), the segment takes as long as its slowest axis, and the other axes are re-timed to
finish with it.

Limits. The axes get a box of accelerations [-alpha, alpha] per segment whose corners lie in
the vehicle's set (|a| <= a_max, |a + g e_z| <= thrust, lean from vertical <= max_tilt) and a
box of velocities [-beta, beta] with corners on |v| = v_max holding both ends' velocities, so
every instant of the line keeps every limit (both sets are convex). Each segment shares its
acceleration box between the axes by balancing their minimum times (a few multiplicative
steps: the slowest axis gets more).

The search (`search`): the velocity at every waypoint from a grid of speeds and directions
(yaw and pitch about a reference direction: the gate's normal, the path's tangent), the best
chain through the grid by dynamic programming (every waypoint's samples against the previous
one's: cost linear in the waypoints; a sample repeating another, as clipped speeds do, is
worked out once), the grid then moved towards or narrowed round the chain
(the anchor's range update), round after round; between rounds the crossing points move
inside their openings (a compass step each, two segments per point). Everything here is
compiled (`collision.compiled`) and takes its problem as two `NamedTuple`s, `Waypoints` and
`Limits`; `planners.motion.racing_line` shapes the result into a flyable trajectory.

The vector model (`retime`, `vector_descent`): the box gives each axis a share of the set, so a
turn gets less than the set holds (measured on AER1217's chain: 2.5 % between the gates). A
segment re-timed as two phases with common switch times (a1 for t1, a coast, a2 for t2) takes
a1, a2 from the ends linearly once the switches are fixed; the switches are searched (a grid,
then compass steps) for the least excess over the limits (|a| <= a_max, thrust, lean at both
phases, |v| <= v_max at the coast), the duration bisected below the box's. Both phases inside
a convex set keep every instant inside it, as the boxes did.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from collision.compiled import compiled
from collision.kernel import part_hits, segment_hits

GRAVITY = 9.81
KIND_START, KIND_GATE, KIND_PASS, KIND_END, KIND_FREE = 0, 1, 2, 3, 4
SHARE_FLOOR = 0.03  # the least share of the acceleration box an axis gets
HIT = 100.0  # s of cost for a checked segment that meets a part
CONE = 1.25  # rad: the widest turn of a waypoint's velocity from its reference direction


@compiled
def axis_min(dx: float, v0: float, v1: float, A: float, V: float):
    """Minimum time of a 1-D double integrator from (0, v0) to (dx, v1), |a| <= A, |v| <= V:
    (T, a1, t1, tc, a2, t2): accelerate a1 for t1, coast tc at the speed reached, a2 for t2."""
    best = (math.inf, 0.0, 0.0, 0.0, 0.0, 0.0)
    if A <= 0.0 or V <= 0.0:
        return best
    for sgn in (1.0, -1.0):  # +A then -A (peak above), or -A then +A (valley below)
        d, w0, w1 = sgn * dx, sgn * v0, sgn * v1
        s = A * d + 0.5 * (w0 * w0 + w1 * w1)
        if s < 0.0:
            continue
        vp = math.sqrt(s)
        if vp < max(w0, w1) - 1e-9:
            continue
        if vp <= V:
            t1, t2, tc = max(0.0, (vp - w0) / A), max(0.0, (vp - w1) / A), 0.0
        else:
            t1, t2 = max(0.0, (V - w0) / A), max(0.0, (V - w1) / A)
            tc = max(0.0, (d - (V * V - w0 * w0) / (2 * A) - (V * V - w1 * w1) / (2 * A)) / V)
        T = t1 + tc + t2
        if T < best[0]:
            best = (T, sgn * A, t1, tc, -sgn * A, t2)
    return best


@compiled
def axis_gap(dx: float, v0: float, v1: float, A: float, V: float):
    """The durations no profile takes, (lo, hi), or (inf, inf): moving on through dx without
    stopping ends at lo (braking to the slowest speed that still covers dx), and the next
    profile must stop, back up and come again (hi)."""
    if v0 < 0.0 or (v0 == 0.0 and v1 < 0.0):
        dx, v0, v1 = -dx, -v0, -v1
    none = (math.inf, math.inf)
    if v0 <= 0.0 or v1 <= 0.0 or dx < 0.0 or A <= 0.0:
        return none
    s = 0.5 * (v0 * v0 + v1 * v1) - A * dx
    if s <= 0.0:  # it can stop within dx: any longer duration waits at a lower speed
        return none
    r = math.sqrt(s)
    if r > min(v0, v1) + 1e-12:  # no direct profile at all: the minimum already backs up
        return none
    lo = max(0.0, (v0 + v1 - 2 * r) / A)
    if r <= V:
        hi = (v0 + v1 + 2 * r) / A
    else:
        hi = (v0 + V) / A + (v1 + V) / A + ((v0 * v0 - V * V + v1 * v1 - V * V) / (2 * A) - dx) / V
    return lo, hi


@compiled
def axis_sync(dx: float, v0: float, v1: float, A: float, V: float, T: float):
    """A profile of exactly duration T within the limits (T >= the axis's minimum time):
    (ok, a1, t1, tc, a2, t2). Two phases with a lowered acceleration (closed form) when that
    keeps |v| <= V, else the minimum-time profile under a lowered limit (bisection)."""
    if T <= 0.0:
        return (abs(dx) < 1e-12 and abs(v1 - v0) < 1e-12), 0.0, 0.0, 0.0, 0.0, 0.0
    m, D = 0.5 * (v0 + v1), v1 - v0
    E = dx - m * T
    root = math.sqrt(4 * E * E + T * T * D * D)
    sgn = 1.0 if E >= 0.0 else -1.0
    a = (2 * abs(E) + root) / (T * T)
    if a <= 1e-12:
        return True, 0.0, T, 0.0, 0.0, 0.0
    t1 = 0.5 * (T + sgn * D / a)
    t2 = T - t1
    peak = v0 + sgn * a * t1
    if a <= A * (1 + 1e-9) and abs(peak) <= V * (1 + 1e-9) and t1 >= 0.0 and t2 >= 0.0:
        return True, sgn * a, t1, 0.0, -sgn * a, t2
    lo, hi = A * 1e-6, A  # minimum time is decreasing in the acceleration limit
    if axis_min(dx, v0, v1, lo, V)[0] < T:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    for _ in range(80):  # until a step changes nothing (then none after it does: ~55 steps)
        mid = 0.5 * (lo + hi)
        if axis_min(dx, v0, v1, mid, V)[0] > T:
            if mid == lo:
                break
            lo = mid
        else:
            if mid == hi:
                break
            hi = mid
    r = axis_min(dx, v0, v1, hi, V)
    if not math.isfinite(r[0]) or abs(r[0] - T) > 1e-6 * max(1.0, T):
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    # the remainder (< 1e-6 s) goes to the coast or the last phase
    if r[3] > 0.0:
        return True, r[1], r[2], max(0.0, T - r[2] - r[5]), r[4], r[5]
    return True, r[1], r[2], 0.0, r[4], max(0.0, T - r[2])


@compiled
def box_scale(wx: float, wy: float, wz: float, a_max: float, thrust: float, tan_tilt: float):
    """The largest s with every corner of the box s*(wx, wy, wz) (w unit, >= 0) in the vehicle's
    accelerations: |a| <= a_max, |a + g e_z| <= thrust (if > 0), lean <= atan(tan_tilt) (if > 0)."""
    s = a_max
    g = GRAVITY
    if thrust > 0.0:  # the corner (+x, +y, +z) pushes thrust most
        s = min(s, -wz * g + math.sqrt(max(0.0, wz * wz * g * g - g * g + thrust * thrust)))
    if tan_tilt > 0.0:  # the corner (+x, +y, -z) leans most
        s = min(s, tan_tilt * g / (math.sqrt(wx * wx + wy * wy) + tan_tilt * wz))
    return max(s, 0.0)


class Waypoints(NamedTuple):
    """The line's waypoints (n): kind (KIND_*), centre `pos` (n, 3), `frame` (n, 3, 3) rows
    (u, d, w) with d the reference direction (times `cross`), the window's half width `half`
    (the crossing point lies within +-half along u and w), the frame's half depth `depth`
    (a gate's crossing keeps its lateral drift over the depth inside the window), `vfix`
    (n, 3) the start's velocity, and `weight` (n - 1,) of each segment's time in the cost."""

    kind: np.ndarray
    pos: np.ndarray
    frame: np.ndarray
    cross: np.ndarray
    half: np.ndarray
    depth: np.ndarray
    vfix: np.ndarray
    weight: np.ndarray
    check: np.ndarray  # (n - 1,) bool: the search keeps these segments clear of the parts
    geo_frame: np.ndarray  # the kernel's geometry of the parts grown by the line's margins
    geo_params: np.ndarray
    vcap: np.ndarray  # (n - 1,) each segment's own speed limit (inf: v_max alone)


class Limits(NamedTuple):
    """The vehicle's limits (thrust and tan_tilt 0: none) and the search's budget."""

    a_max: float
    v_max: float
    thrust: float
    tan_tilt: float
    vmin: float  # m/s along the crossing direction at every gate
    samples: int  # grid points per dimension (speed, yaw, pitch)
    rounds: int  # grid rounds
    share_steps: int  # balancing steps of a segment's acceleration shares
    check_step: float  # m between the samples of a checked segment


@compiled
def waypoint_cap(k: int, wp: Waypoints, lim: Limits) -> float:
    """The speed limit at waypoint k: v_max, or the cap of a segment it ends or starts."""
    v = lim.v_max
    if k > 0:
        v = min(v, wp.vcap[k - 1])
    if k < len(wp.kind) - 1:
        v = min(v, wp.vcap[k])
    return v


@compiled
def velocity_box(v0: np.ndarray, v1: np.ndarray, chord, v_max: float):
    """beta (b_x, b_y, b_z): a box holding both velocities with its corners on |v| = v_max,
    what is left shared by the chord's direction; b_x < 0 if no such box holds both. Tuples,
    not arrays, here and in `segment`: the search calls it for every pair of its grids'
    samples, and a small array's allocation cost more than the arithmetic."""
    b0, b1, b2 = (
        max(abs(v0[0]), abs(v1[0])),
        max(abs(v0[1]), abs(v1[1])),
        max(abs(v0[2]), abs(v1[2])),
    )
    need = b0 * b0 + b1 * b1 + b2 * b2
    rest = v_max * v_max - need
    if rest < -1e-12:
        return -1.0, b1, b2
    rest = max(rest, 0.0)
    c0, c1, c2 = chord[0], chord[1], chord[2]
    cn = c0 * c0 + c1 * c1 + c2 * c2
    s0 = s1 = s2 = 1.0 / 3.0
    if cn > 1e-18:
        s0 = (c0 * c0 + 0.02 * cn) / (1.06 * cn)
        s1 = (c1 * c1 + 0.02 * cn) / (1.06 * cn)
        s2 = (c2 * c2 + 0.02 * cn) / (1.06 * cn)
    return (
        math.sqrt(b0 * b0 + rest * s0),
        math.sqrt(b1 * b1 + rest * s1),
        math.sqrt(b2 * b2 + rest * s2),
    )


@compiled
def _axis_time(dx: float, v0: float, v1: float, a: float, b: float, free_end: bool) -> float:
    if free_end:  # brake to rest anywhere
        return abs(v0) / a if a > 0 else (0.0 if v0 == 0 else math.inf)
    return axis_min(dx, v0, v1, a, b)[0]


@compiled
def _past_gaps(T: float, dx, v0, v1, alpha, beta) -> float:
    """T pushed past every axis's gap (durations no profile of that axis takes): three passes
    over the axes (a push past one axis's gap may land in another's), each axis's gap worked
    out once (it does not depend on T), none after a pass that pushed nothing."""
    lo0, hi0 = axis_gap(dx[0], v0[0], v1[0], alpha[0], beta[0])
    lo1, hi1 = axis_gap(dx[1], v0[1], v1[1], alpha[1], beta[1])
    lo2, hi2 = axis_gap(dx[2], v0[2], v1[2], alpha[2], beta[2])
    for _ in range(3):
        start = T
        if lo0 < T < hi0:
            T = hi0 * (1 + 1e-9) + 1e-12
        if lo1 < T < hi1:
            T = hi1 * (1 + 1e-9) + 1e-12
        if lo2 < T < hi2:
            T = hi2 * (1 + 1e-9) + 1e-12
        if T == start:
            break
    return T


@compiled
def segment(p0, v0, p1, v1, free_end: bool, lim: Limits, v_cap: float):
    """(T, alpha, beta) of the segment from (p0, v0) to (p1, v1) (free_end: braking to rest
    from (p0, v0)): the acceleration box shared by balancing the axes' minimum times; T inf
    if the ends do not fit one velocity box (of corners on min(v_max, v_cap)). alpha and beta
    are (x, y, z) tuples (see `velocity_box`)."""
    dx = (p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2])
    chord = (v0[0], v0[1], v0[2]) if free_end else dx
    beta = velocity_box(v0, v0 if free_end else v1, chord, min(lim.v_max, v_cap))
    alpha = (0.0, 0.0, 0.0)
    if beta[0] < 0.0:
        return math.inf, alpha, beta
    w0 = abs(chord[0]) + abs(v0[0] - (0.0 if free_end else v1[0])) * 0.05
    w1 = abs(chord[1]) + abs(v0[1] - (0.0 if free_end else v1[1])) * 0.05
    w2 = abs(chord[2]) + abs(v0[2] - (0.0 if free_end else v1[2])) * 0.05
    cn = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    if cn > 1e-12:
        w0, w1, w2 = max(w0 / cn, SHARE_FLOOR), max(w1 / cn, SHARE_FLOOR), max(w2 / cn, SHARE_FLOOR)
    else:
        w0 = w1 = w2 = 1.0
    best = math.inf
    for step in range(lim.share_steps + 1):
        n = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        w0, w1, w2 = w0 / n, w1 / n, w2 / n
        s = box_scale(w0, w1, w2, lim.a_max, lim.thrust, lim.tan_tilt)
        a = (s * w0, s * w1, s * w2)
        t0 = _axis_time(dx[0], v0[0], v1[0], a[0], beta[0], free_end)
        t1 = _axis_time(dx[1], v0[1], v1[1], a[1], beta[1], free_end)
        t2 = _axis_time(dx[2], v0[2], v1[2], a[2], beta[2], free_end)
        T = max(t0, max(t1, t2))
        if not free_end and math.isfinite(T):
            T = _past_gaps(T, dx, v0, v1, a, beta)
        if T < best:
            best = T
            alpha = a
        if step == lim.share_steps or not math.isfinite(T) or T <= 0.0:
            break
        # the faster axes give some of their share to the slowest
        w0 = max(w0 * math.sqrt(max(t0, 1e-9 * T) / T), SHARE_FLOOR)
        w1 = max(w1 * math.sqrt(max(t1, 1e-9 * T) / T), SHARE_FLOOR)
        w2 = max(w2 * math.sqrt(max(t2, 1e-9 * T) / T), SHARE_FLOOR)
    return best, alpha, beta


@compiled
def position(k: int, wp: Waypoints, off: np.ndarray) -> np.ndarray:
    p = wp.pos[k].copy()
    if wp.half[k] > 0.0:
        p += off[k, 0] * wp.frame[k, 0] + off[k, 1] * wp.frame[k, 2]
    return p


@compiled
def direction(k: int, wp: Waypoints, speed: float, yaw: float, pitch: float) -> np.ndarray:
    """The velocity `speed` turned by yaw (towards u) and pitch (towards w) from d."""
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    f = wp.frame[k]
    return speed * (cy * cp * wp.cross[k] * f[1] + sy * cp * f[0] + sp * f[2])


@compiled
def cone(k: int, wp: Waypoints, off: np.ndarray):
    """(yaw, pitch) half-widths of waypoint k's velocity cone: a gate's straight pass over its
    depth stays inside its window."""
    if wp.kind[k] != KIND_GATE or wp.depth[k] <= 0.0:
        return CONE, CONE
    cu = math.atan(max(wp.half[k] - abs(off[k, 0]), 0.0) / wp.depth[k])
    cw = math.atan(max(wp.half[k] - abs(off[k, 1]), 0.0) / wp.depth[k])
    return min(cu, CONE), min(cw, CONE)


@compiled
def fixed(k: int, wp: Waypoints) -> bool:
    """Waypoints whose velocity is not searched: the start, the goal (at rest), a free end."""
    return wp.kind[k] != KIND_GATE and wp.kind[k] != KIND_PASS


@compiled
def samples(k: int, wp: Waypoints, lim: Limits, off, rng: np.ndarray) -> np.ndarray:
    """The grid of waypoint k's velocities (m^3, 3) over rng[k] (speed, yaw, pitch ranges),
    a gate's speed raised to keep vmin along its normal (a row of nan: no such speed)."""
    m = lim.samples
    out = np.empty((m * m * m, 3))
    top = 0.999 * waypoint_cap(k, wp, lim)
    q = 0
    for a in range(m):
        for b in range(m):
            for c in range(m):
                f = (a / (m - 1), b / (m - 1), c / (m - 1)) if m > 1 else (0.5, 0.5, 0.5)
                s = rng[k, 0, 0] + f[0] * (rng[k, 0, 1] - rng[k, 0, 0])
                y = rng[k, 1, 0] + f[1] * (rng[k, 1, 1] - rng[k, 1, 0])
                p = rng[k, 2, 0] + f[2] * (rng[k, 2, 1] - rng[k, 2, 0])
                s = min(s, top)
                if wp.kind[k] == KIND_GATE:
                    along = math.cos(y) * math.cos(p)
                    need = lim.vmin / along if along > 1e-9 else math.inf
                    if need > top:
                        out[q, :] = math.nan
                        q += 1
                        continue
                    s = max(s, need)
                out[q] = direction(k, wp, s, y, p)
                q += 1
    return out


@compiled
def phase_position(x0: float, v0: float, ph: np.ndarray, t: float) -> float:
    """Position at t of one axis's profile ph = (a1, t1, tc, a2, t2) from (x0, v0)."""
    a1, t1, tc, a2, t2 = ph[0], ph[1], ph[2], ph[3], ph[4]
    d1 = min(t, t1)
    d2 = min(max(t - t1, 0.0), tc)
    d3 = min(max(t - t1 - tc, 0.0), t2)
    vc = v0 + a1 * t1
    return x0 + v0 * d1 + 0.5 * a1 * d1 * d1 + vc * (d2 + d3) + 0.5 * a2 * d3 * d3


@compiled
def phase_range(x0: float, v0: float, ph: np.ndarray, T: float):
    """(low, high) of one axis's profile from (x0, v0) over [0, T]: at its ends or where its
    velocity is zero (once in each phase of constant acceleration at most)."""
    a1, t1, tc, a2 = ph[0], ph[1], ph[2], ph[3]
    lo = hi = x0
    x = phase_position(x0, v0, ph, T)
    lo, hi = min(lo, x), max(hi, x)
    if a1 != 0.0 and 0.0 < -v0 / a1 < min(t1, T):
        x = phase_position(x0, v0, ph, -v0 / a1)
        lo, hi = min(lo, x), max(hi, x)
    vc = v0 + a1 * t1
    if a2 != 0.0:
        t = t1 + tc - vc / a2
        if t1 + tc < t < T:
            x = phase_position(x0, v0, ph, t)
            lo, hi = min(lo, x), max(hi, x)
    return lo, hi


CULL_PAD = 1e-7  # m the segment's box is grown by: far above the rounding of its samples


@compiled
def segment_clear(p0, v0, p1, v1, T: float, alpha, beta, wp: Waypoints, lim: Limits) -> bool:
    """The synchronised segment (duration T) sampled every `check_step` m at the speed limit
    misses every grown part (a segment that cannot be synchronised counts as clear: the line
    stretches it, and the dense check judges it). The kernel's broad phase once for the whole
    segment: its samples tested against the parts whose boxes meet the segment's box only
    (none: clear), the same exact tests as `segment_hits` on each sample's piece (the pieces
    lie in that box); a box outside the arena takes `segment_hits` on every piece."""
    ph = np.empty((3, 5))
    for i in range(3):
        r = axis_sync(p1[i] - p0[i], v0[i], v1[i], alpha[i], beta[i], T)
        if not r[0]:
            return True
        ph[i, 0], ph[i, 1], ph[i, 2], ph[i, 3], ph[i, 4] = r[1], r[2], r[3], r[4], r[5]
    return phases_clear(p0, v0, ph, T, wp, lim)


@compiled
def phases_clear(p0, v0, ph: np.ndarray, T: float, wp: Waypoints, lim: Limits) -> bool:
    """The segment of phases ph (3, 5) from (p0, v0), duration T, sampled every `check_step` m
    at the speed limit, misses every grown part."""
    steps = max(2, int(math.ceil(T * lim.v_max / lim.check_step)))
    frame = wp.geo_frame
    parts = frame.shape[1] - 2
    box = np.empty(6)
    for i in range(3):
        lo, hi = phase_range(p0[i], v0[i], ph[i], T)
        box[i], box[3 + i] = lo - CULL_PAD, hi + CULL_PAD
    inside = True
    for i in range(3):  # False for a NaN
        inside = inside and box[i] >= frame[i, parts + 1] and box[3 + i] <= frame[3 + i, parts + 1]
    near = np.empty(parts, dtype=np.int64)
    m = 0
    if inside:
        for k in range(parts):
            if (
                box[3] >= frame[0, k] and box[0] <= frame[3, k]
                and box[4] >= frame[1, k] and box[1] <= frame[4, k]
                and box[5] >= frame[2, k] and box[2] <= frame[5, k]
            ):  # fmt: skip
                near[m] = k
                m += 1
        if m == 0:
            return True
    geo = (wp.geo_frame, wp.geo_params)
    ax, ay, az = p0[0], p0[1], p0[2]
    for q in range(1, steps + 1):
        t = T * q / steps
        bx = phase_position(p0[0], v0[0], ph[0], t)
        by = phase_position(p0[1], v0[1], ph[1], t)
        bz = phase_position(p0[2], v0[2], ph[2], t)
        if not inside:
            if segment_hits(ax, ay, az, bx, by, bz, geo):
                return False
        else:
            sx0, sx1 = min(ax, bx), max(ax, bx)
            sy0, sy1 = min(ay, by), max(ay, by)
            sz0, sz1 = min(az, bz), max(az, bz)
            for j in range(m):
                k = near[j]
                if (
                    sx1 >= frame[0, k] and sx0 <= frame[3, k]
                    and sy1 >= frame[1, k] and sy0 <= frame[4, k]
                    and sz1 >= frame[2, k] and sz0 <= frame[5, k]
                    and part_hits(ax, ay, az, bx, by, bz, geo, k)
                ):  # fmt: skip
                    return False
        ax, ay, az = bx, by, bz
    return True


@compiled
def _pair_time(j, p0, v0, p1, v1, wp: Waypoints, lim: Limits) -> float:
    """Segment j's weighted time (inf where its ends fit no velocity box)."""
    if math.isnan(v0[0]) or math.isnan(v1[0]):
        return math.inf
    return wp.weight[j] * segment(p0, v0, p1, v1, wp.kind[j + 1] == KIND_FREE, lim, wp.vcap[j])[0]


@compiled
def _pair_floor(j, p0, v0, p1, v1, wp: Waypoints, lim: Limits) -> float:
    """A lower bound of `_pair_time` for a fraction of its cost: each axis alone with the
    whole a_max and the segment's speed limit (the segment's boxes lie inside both, and an
    axis's minimum time only falls as its limits grow)."""
    if math.isnan(v0[0]) or math.isnan(v1[0]):
        return math.inf
    A, V = lim.a_max, min(lim.v_max, wp.vcap[j])
    if wp.kind[j + 1] == KIND_FREE:  # braking to rest anywhere
        T = max(abs(v0[0]), max(abs(v0[1]), abs(v0[2]))) / A
    else:
        T = axis_min(p1[0] - p0[0], v0[0], v1[0], A, V)[0]
        T = max(T, axis_min(p1[1] - p0[1], v0[1], v1[1], A, V)[0])
        T = max(T, axis_min(p1[2] - p0[2], v0[2], v1[2], A, V)[0])
    return wp.weight[j] * T


@compiled
def _checked(j: int, wp: Waypoints) -> bool:
    """Segment j is one the search keeps clear of the parts (a free end's braking is not)."""
    return wp.check[j] and wp.kind[j + 1] != KIND_FREE


@compiled
def _pair_clear(j, p0, v0, p1, v1, wp: Waypoints, lim: Limits) -> bool:
    """Segment j misses the grown parts (or is not a checked one)."""
    if not _checked(j, wp):
        return True
    T, alpha, beta = segment(p0, v0, p1, v1, False, lim, wp.vcap[j])
    return not math.isfinite(T) or segment_clear(p0, v0, p1, v1, T, alpha, beta, wp, lim)


@compiled
def _pair_cost(j, p0, v0, p1, v1, wp: Waypoints, lim: Limits) -> float:
    """The weighted time, HIT more for a checked segment that meets a part (the search takes
    it only when nothing else joins, and the repair then adds a waypoint)."""
    c = _pair_time(j, p0, v0, p1, v1, wp, lim)
    if math.isfinite(c) and not _pair_clear(j, p0, v0, p1, v1, wp, lim):
        c += HIT
    return c


@compiled
def _cheapest(k: int, b: int, cost, grid, count, pos, wp: Waypoints, lim: Limits, trial, rep,
              exact):  # fmt: skip
    """(cost, parent) of waypoint k's sample b over an unchecked segment: the least of the
    previous samples' costs plus the pair's time, the pair's time worked out only where its
    floor (`_pair_floor`) does not already exceed the best so far, and once for samples that
    repeat one (`rep`: the same velocity, so the same cost and time; `exact` keeps the times
    worked out). Equal bests (clipped speeds repeat a sample) are settled as trying every pair
    settles them (argsort's first), so the chain is the one every pair gives, bit for bit."""
    j = k - 1
    first, low = -1, math.inf
    for a in range(count[j]):
        f = math.inf
        if rep[j, a] != a:
            f = trial[rep[j, a]]
        elif math.isfinite(cost[j, a]):
            f = cost[j, a] + _pair_floor(j, pos[j], grid[j, a], pos[k], grid[k, b], wp, lim)
        trial[a] = f
        if f < low:
            first, low = a, f
    if first < 0:  # no predecessor is reached: as every pair would say
        return math.inf, int(np.argsort(trial[: count[j]])[0])
    best = cost[j, first] + _pair_time(j, pos[j], grid[j, first], pos[k], grid[k, b], wp, lim)
    exact[first] = best
    arg, tied = first, False
    for a in range(count[j]):
        if a == first or trial[a] > best:
            continue
        if rep[j, a] != a:  # worked out already: its floor is its original's, not above best
            t = exact[rep[j, a]]
        else:
            t = cost[j, a] + _pair_time(j, pos[j], grid[j, a], pos[k], grid[k, b], wp, lim)
        exact[a] = t
        if t < best:
            best, arg, tied = t, a, False
        elif t == best:
            tied = True
    if tied:  # rare: every pair's time, and argsort's pick among the equals
        _trials(k, b, cost, grid, count, pos, wp, lim, trial, rep, None)
        arg = int(np.argsort(trial[: count[j]])[0])
        best = trial[arg]
    return best, arg


@compiled
def _trials(k: int, b: int, cost, grid, count, pos, wp: Waypoints, lim: Limits, trial, rep,
            boxes) -> None:  # fmt: skip
    """Into `trial`: every predecessor's cost plus its pair's time to waypoint k's sample b
    (a repeated sample's copied); into `boxes` (if given; m^3, 7): each segment's (T, alpha,
    beta), for its check."""
    j = k - 1
    for a in range(count[j]):
        if rep[j, a] != a:
            trial[a] = trial[rep[j, a]]
            continue
        trial[a] = math.inf
        if not math.isfinite(cost[j, a]) or math.isnan(grid[j, a, 0]) or math.isnan(grid[k, b, 0]):
            continue
        T, alpha, beta = segment(pos[j], grid[j, a], pos[k], grid[k, b], wp.kind[k] == KIND_FREE,
                                 lim, wp.vcap[j])  # fmt: skip
        trial[a] = cost[j, a] + wp.weight[j] * T
        if boxes is not None:
            boxes[a, 0] = T
            boxes[a, 1], boxes[a, 2], boxes[a, 3] = alpha
            boxes[a, 4], boxes[a, 5], boxes[a, 6] = beta


@compiled
def _cheapest_clear(k: int, b: int, cost, grid, count, pos, wp: Waypoints, lim: Limits, trial,
                    rep, boxes, hit):  # fmt: skip
    """(cost, parent) of waypoint k's sample b over a checked segment: the cheapest pair that
    is clear, the pairs tested cheapest first (lazily; a repeated sample's test is its
    original's, `hit`; the segment's boxes kept from its time); none clear before the
    cheapest plus HIT: that one, HIT more."""
    j = k - 1
    checked = _checked(j, wp)
    _trials(k, b, cost, grid, count, pos, wp, lim, trial, rep, boxes)
    order = np.argsort(trial[: count[j]])
    best, arg = math.inf, int(order[0])
    if math.isfinite(trial[arg]):
        best = trial[arg] + HIT
    for a in range(count[j]):
        hit[a] = False
    for a in order:
        if not math.isfinite(trial[a]) or trial[a] >= best:
            break
        r = rep[j, a]
        if hit[r]:
            continue
        T = boxes[r, 0]
        alpha = (boxes[r, 1], boxes[r, 2], boxes[r, 3])
        beta = (boxes[r, 4], boxes[r, 5], boxes[r, 6])
        clear = not checked or not math.isfinite(T)
        if not clear:
            clear = segment_clear(pos[j], grid[j, a], pos[k], grid[k, b], T, alpha, beta, wp, lim)
        if clear:
            best, arg = trial[a], int(a)
            break
        hit[r] = True
    return best, arg


@compiled
def _repeats(grid, count, rep) -> None:
    """rep[k, b]: the first sample of waypoint k's grid with sample b's velocity (bit for bit;
    the rows of nan alike), b itself if none before it."""
    for k in range(grid.shape[0]):
        for b in range(count[k]):
            rep[k, b] = b
            for c in range(b):
                same = True
                for i in range(3):
                    x, y = grid[k, b, i], grid[k, c, i]
                    if math.isnan(x) and math.isnan(y):
                        continue
                    if x != y or math.copysign(1.0, x) != math.copysign(1.0, y):
                        same = False
                        break
                if same:
                    rep[k, b] = rep[k, c]
                    break


@compiled
def chain(wp: Waypoints, lim: Limits, off: np.ndarray, vel: np.ndarray, rng: np.ndarray):
    """One round of the graph search: the fastest chain of velocities through every
    waypoint's grid (the fixed ones keep `vel`), written into `vel`; (cost, grid index of
    each waypoint's choice (n,)). A sample that repeats another (clipped speeds) takes its
    cost and parent: the same arithmetic would give them."""
    n = len(wp.kind)
    m3 = lim.samples**3
    grid = np.full((n, m3, 3), math.nan)
    count = np.ones(n, dtype=np.int64)
    for k in range(n):
        if fixed(k, wp):
            grid[k, 0] = vel[k]
        else:
            grid[k] = samples(k, wp, lim, off, rng)
            count[k] = m3
    rep = np.empty((n, m3), dtype=np.int64)
    _repeats(grid, count, rep)
    cost = np.full((n, m3), math.inf)
    parent = np.zeros((n, m3), dtype=np.int64)
    cost[0, 0] = 0.0
    pos = np.empty((n, 3))
    for k in range(n):
        pos[k] = position(k, wp, off)
    scratch = np.empty(m3)
    exact = np.empty(m3)
    boxes = np.empty((m3, 7))
    hit = np.zeros(m3, dtype=np.bool_)
    for k in range(1, n):
        unchecked = not _checked(k - 1, wp)
        for b in range(count[k]):
            if rep[k, b] != b:
                cost[k, b], parent[k, b] = cost[k, rep[k, b]], parent[k, rep[k, b]]
                continue
            if unchecked:  # the cheapest pair, the floors skipping those that cannot be it
                c, a = _cheapest(k, b, cost, grid, count, pos, wp, lim, scratch, rep, exact)
            else:
                c, a = _cheapest_clear(k, b, cost, grid, count, pos, wp, lim, scratch, rep,
                                       boxes, hit)  # fmt: skip
            cost[k, b], parent[k, b] = c, a
    pick = np.zeros(n, dtype=np.int64)
    b = int(np.argmin(cost[n - 1, : count[n - 1]]))
    total = cost[n - 1, b]
    for k in range(n - 1, -1, -1):
        pick[k] = b
        vel[k] = grid[k, b]
        b = parent[k, b]
    return total, pick


@compiled
def narrow(k: int, wp: Waypoints, lim: Limits, off, rng: np.ndarray, idx: int) -> None:
    """The anchor's range update for waypoint k: a choice at the grid's edge moves the range
    half its width that way, one inside narrows it to half round it; kept within bounds."""
    m = lim.samples
    ind = (idx // (m * m), (idx // m) % m, idx % m)
    cy, cp = cone(k, wp, off)
    lo = (0.0 if wp.kind[k] == KIND_PASS else lim.vmin, -cy, -cp)
    hi = (0.999 * waypoint_cap(k, wp, lim), cy, cp)
    for d in range(3):
        a, b = rng[k, d, 0], rng[k, d, 1]
        h = 0.5 * (b - a)
        if ind[d] == 0 and m > 2:
            a, b = a - h, b - h
        elif ind[d] == m - 1 and m > 2:
            a, b = a + h, b + h
        else:
            centre = a + (b - a) * ind[d] / max(m - 1, 1)
            a, b = centre - 0.5 * h, centre + 0.5 * h
        width = b - a
        if a < lo[d]:
            a, b = lo[d], min(hi[d], lo[d] + width)
        if b > hi[d]:
            a, b = max(lo[d], hi[d] - width), hi[d]
        rng[k, d, 0], rng[k, d, 1] = a, b


@compiled
def crossing_cost(k: int, wp: Waypoints, lim: Limits, off, vel) -> float:
    """The time of the (up to two) segments waypoint k's crossing point touches."""
    n = len(wp.kind)
    total = 0.0
    pk = position(k, wp, off)
    if k > 0:
        total += _pair_cost(k - 1, position(k - 1, wp, off), vel[k - 1], pk, vel[k], wp, lim)
    if k < n - 1:
        total += _pair_cost(k, pk, vel[k], position(k + 1, wp, off), vel[k + 1], wp, lim)
    return total


@compiled
def _in_window(k: int, wp: Waypoints, off, vel) -> bool:
    """The crossing point in its window, and a gate's straight pass over its depth too."""
    h = wp.half[k]
    if abs(off[k, 0]) > h or abs(off[k, 1]) > h:
        return False
    if wp.kind[k] != KIND_GATE or wp.depth[k] <= 0.0:
        return True
    f = wp.frame[k]
    vd = wp.cross[k] * (vel[k, 0] * f[1, 0] + vel[k, 1] * f[1, 1] + vel[k, 2] * f[1, 2])
    if vd <= 0.0:
        return False
    vu = vel[k, 0] * f[0, 0] + vel[k, 1] * f[0, 1] + vel[k, 2] * f[0, 2]
    vw = vel[k, 0] * f[2, 0] + vel[k, 1] * f[2, 1] + vel[k, 2] * f[2, 2]
    d = wp.depth[k]
    return (
        abs(off[k, 0]) + d * abs(vu) / vd <= h + 1e-9
        and abs(off[k, 1]) + d * abs(vw) / vd <= h + 1e-9
    )


@compiled
def move_crossings(wp: Waypoints, lim: Limits, off, vel, step: np.ndarray, sweeps: int) -> None:
    """Compass steps of every window's crossing point (the velocities kept), each judged by
    the segments it touches; step (n,) grows on success and halves on failure."""
    n = len(wp.kind)
    for _ in range(sweeps):
        for k in range(n):
            if wp.half[k] <= 0.0 or step[k] < 1e-4:
                continue
            base = crossing_cost(k, wp, lim, off, vel)
            moved = False
            for d in range(2):
                for sgn in (1.0, -1.0):
                    old = off[k, d]
                    off[k, d] = min(max(old + sgn * step[k], -wp.half[k]), wp.half[k])
                    if off[k, d] != old and _in_window(k, wp, off, vel):
                        c = crossing_cost(k, wp, lim, off, vel)
                        if c < base - 1e-12:
                            base, moved = c, True
                            break
                    off[k, d] = old
            step[k] = step[k] * 1.5 if moved else step[k] * 0.5


@compiled
def search(wp: Waypoints, lim: Limits, off: np.ndarray, vel: np.ndarray, rng: np.ndarray) -> float:
    """Rounds of the graph search over the velocities, the ranges narrowed round each chain
    and the crossing points moved between rounds; `off`, `vel`, `rng` updated in place.
    Returns the cost (the weighted time)."""
    n = len(wp.kind)
    step = np.empty(n)
    for k in range(n):
        step[k] = 0.25 * wp.half[k]
    total = math.inf
    for r in range(lim.rounds):
        total, pick = chain(wp, lim, off, vel, rng)
        if not math.isfinite(total):
            return total
        for k in range(n):
            if not fixed(k, wp):
                narrow(k, wp, lim, off, rng, pick[k])
        if r % 2 == 1:
            move_crossings(wp, lim, off, vel, step, 3)
    return total


@compiled
def profiles(wp: Waypoints, lim: Limits, off: np.ndarray, vel: np.ndarray):
    """The line: waypoint positions and velocities (n, 3), segment times (n-1,), and each
    segment's per-axis phases (n-1, 3, 5: a1, t1, tc, a2, t2); ok False if an axis could not
    be re-timed (the segment is stretched until it can)."""
    n = len(wp.kind)
    P = np.zeros((n, 3))
    V = vel.copy()
    for k in range(n):
        P[k] = position(k, wp, off)
    T = np.zeros(n - 1)
    ph = np.zeros((n - 1, 3, 5))
    ok = True
    for j in range(n - 1):
        free_end = wp.kind[j + 1] == KIND_FREE
        Tj, alpha, beta = segment(P[j], V[j], P[j + 1], V[j + 1], free_end, lim, wp.vcap[j])
        if not math.isfinite(Tj):
            return P, V, T, ph, False
        if free_end:
            for i in range(3):
                t = abs(V[j, i]) / alpha[i] if alpha[i] > 0 else 0.0
                a = -math.copysign(alpha[i], V[j, i]) if t > 0 else 0.0
                ph[j, i] = (a, t, 0.0, 0.0, Tj - t)  # brake, then rest
                P[j + 1, i] = P[j, i] + V[j, i] * t + 0.5 * a * t * t
            V[j + 1] = 0.0
            T[j] = Tj
            continue
        good = False
        for _ in range(200):
            good = True
            for i in range(3):
                r = axis_sync(P[j + 1, i] - P[j, i], V[j, i], V[j + 1, i], alpha[i], beta[i], Tj)
                if not r[0]:
                    good = False
                    break
                ph[j, i] = (r[1], r[2], r[3], r[4], r[5])
            if good:
                break
            Tj *= 1.005
        ok = ok and good
        T[j] = Tj
    return P, V, T, ph, ok


# ---- the vector re-timing: one acceleration vector per phase, common switch times ------------

VECTOR_GRID = 8  # switch fractions per dimension tried before the compass steps
FIT_GIVE_UP = 1.25  # a grid's least excess above this: no profile of that duration


@compiled
def accel_excess(ax: float, ay: float, az: float, lim: Limits) -> float:
    """The largest ratio of an acceleration to the vehicle's limits (<= 1: inside the set):
    |a| / a_max, |a + g e_z| / thrust, lean / tan_tilt (inf where it points below free fall)."""
    r = math.sqrt(ax * ax + ay * ay + az * az) / lim.a_max
    up = az + GRAVITY
    if lim.thrust > 0.0:
        r = max(r, math.sqrt(ax * ax + ay * ay + up * up) / lim.thrust)
    if lim.tan_tilt > 0.0:
        side = math.sqrt(ax * ax + ay * ay)
        if up <= 0.0:
            return math.inf
        r = max(r, side / (lim.tan_tilt * up))
    return r


@compiled
def two_phase(dp, v0, v1, T: float, f1: float, fc: float, V: float, lim: Limits, acc) -> float:
    """The two-phase profile of duration T: a1 for f1 T, a coast of fc T, a2 for the rest,
    (a1, a2) solved from the ends (linear); written into acc (2, 3). Its excess over the limits
    (<= 1: every instant inside, the speed at the coast within V)."""
    t1, tc = f1 * T, fc * T
    t2 = T - t1 - tc
    if t1 <= 1e-9 * T or t2 <= 1e-9 * T:
        return math.inf
    det = -0.5 * t1 * t2 * (t1 + t2 + 2.0 * tc)
    m21 = 0.5 * t1 * t1 + t1 * (tc + t2)
    m22 = 0.5 * t2 * t2
    vc2 = 0.0
    for i in range(3):
        dv = v1[i] - v0[i]
        dx = dp[i] - v0[i] * T
        acc[0, i] = (m22 * dv - t2 * dx) / det
        acc[1, i] = (-m21 * dv + t1 * dx) / det
        vc = v0[i] + acc[0, i] * t1
        vc2 += vc * vc
    r = math.sqrt(vc2) / V
    r = max(r, accel_excess(acc[0, 0], acc[0, 1], acc[0, 2], lim))
    return max(r, accel_excess(acc[1, 0], acc[1, 1], acc[1, 2], lim))


@compiled
def two_phase_fit(dp, v0, v1, T: float, V: float, lim: Limits, best) -> float:
    """The least excess of a two-phase profile of duration T over its switch fractions (a grid,
    then compass steps from its best), stopping at the first inside the limits; best (2,) gets
    its (f1, fc); a valid (f1, fc) already in best (the last duration's) is tried first."""
    acc = np.empty((2, 3))
    m = VECTOR_GRID
    low = math.inf
    if best[0] > 0.0 and best[1] >= 0.0 and best[0] + best[1] < 1.0:
        low = two_phase(dp, v0, v1, T, best[0], best[1], V, lim, acc)
        if low <= 1.0:
            return low
    for a in range(1, m):
        for c in range(0, m - a):
            f1, fc = a / m, c / m
            e = two_phase(dp, v0, v1, T, f1, fc, V, lim, acc)
            if e < low:
                low, best[0], best[1] = e, f1, fc
                if low <= 1.0:
                    return low
    if low > FIT_GIVE_UP:  # far outside at every grid point: the compass will not get in
        return low
    step = 0.5 / m
    while step > 2e-4:
        if step < 0.01 and low > 1.02:  # converging outside
            return low
        moved = False
        for d in range(4):
            f1 = best[0] + (step if d == 0 else (-step if d == 1 else 0.0))
            fc = best[1] + (step if d == 2 else (-step if d == 3 else 0.0))
            if f1 <= 0.0 or fc < 0.0 or f1 + fc >= 1.0:
                continue
            e = two_phase(dp, v0, v1, T, f1, fc, V, lim, acc)
            if e < low:
                low, best[0], best[1], moved = e, f1, fc, True
                if low <= 1.0:
                    return low
                break
        if not moved:
            step *= 0.5
    return low


@compiled
def vector_segment(
    p0, v0, p1, v1, T_box: float, V: float, lim: Limits, low: float = 0.5, steps: int = 14
):
    """(T, f1, fc): the shortest two-phase profile found from (p0, v0) to (p1, v1) no longer
    than T_box (`steps` halvings of the duration between low T_box and T_box); T inf if none
    fits within T_box."""
    dp = p1 - p0
    best = np.zeros(2)
    if not math.isfinite(T_box) or T_box <= 0.0:
        return math.inf, 0.0, 0.0
    if two_phase_fit(dp, v0, v1, T_box, V, lim, best) > 1.0:
        return math.inf, 0.0, 0.0
    hi, f1, fc = T_box, best[0], best[1]
    lo = low * T_box
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if two_phase_fit(dp, v0, v1, mid, V, lim, best) <= 1.0:
            hi, f1, fc = mid, best[0], best[1]
        else:
            lo = mid
    return hi, f1, fc


@compiled
def vector_phases(p0, v0, p1, v1, T: float, f1: float, fc: float, V: float, lim: Limits):
    """The two-phase profile as the line's per-axis phases (3, 5), every axis switching at
    the same times; ok False if it leaves the limits."""
    acc = np.empty((2, 3))
    e = two_phase(p1 - p0, v0, v1, T, f1, fc, V, lim, acc)
    ph = np.zeros((3, 5))
    t1, tc = f1 * T, fc * T
    for i in range(3):
        ph[i, 0], ph[i, 1], ph[i, 2], ph[i, 3], ph[i, 4] = acc[0, i], t1, tc, acc[1, i], T - t1 - tc
    return e <= 1.0, ph


@compiled
def retime(wp: Waypoints, lim: Limits, P, V, T, ph, use):
    """The line's segments re-timed, where `use` (n-1,) allows it, by the two-phase vector
    profile when that is shorter than the box's and (sampled every `check_step` m) misses the
    grown parts where the box's does: the same waypoint states, the acceleration anywhere in
    the vehicle's set instead of in a box. Returns (T, ph, changed (n-1,) bool), new arrays."""
    n = len(T)
    T2 = T.copy()
    ph2 = ph.copy()
    changed = np.zeros(n, dtype=np.bool_)
    for j in range(n):
        if not use[j] or wp.kind[j + 1] == KIND_FREE:
            continue
        cap = min(lim.v_max, wp.vcap[j])
        Tv, f1, fc = vector_segment(P[j], V[j], P[j + 1], V[j + 1], T[j], cap, lim)
        if not Tv < T[j] * (1.0 - 1e-6):
            continue
        ok, q = vector_phases(P[j], V[j], P[j + 1], V[j + 1], Tv, f1, fc, cap, lim)
        if not ok:
            continue
        # kept as clear as the box's (one that already comes nearer: the dense check judges)
        if phases_clear(P[j], V[j], q, Tv, wp, lim) or not phases_clear(
            P[j], V[j], ph[j], T[j], wp, lim
        ):
            T2[j], ph2[j], changed[j] = Tv, q, True
    return T2, ph2, changed


DESCENT_STEP = 0.25  # m/s: the first compass step of a waypoint's velocity
DESCENT_MIN = 0.02  # m/s: the least
MOVE_MIN = 0.003  # m: the least step of a crossing point
DESCENT_MOVES = 12  # per waypoint: +-x, y, z of its velocity, +-u, w of its crossing, +-speed
DESCENT_REACH = 0.8  # a step is not tried further when the second segment must lose 20 % to pay


@compiled
def _vector_time(j: int, P, V, T_hi: float, wp: Waypoints, lim: Limits, clear: bool, out):
    """Segment j's two-phase time under T_hi (its phases into out (3, 5)); inf if none, or if
    `clear` and its samples meet a grown part."""
    cap = min(lim.v_max, wp.vcap[j])
    Tv, f1, fc = vector_segment(P[j], V[j], P[j + 1], V[j + 1], T_hi, cap, lim, 0.8, 11)
    if not math.isfinite(Tv):
        return math.inf
    ok, q = vector_phases(P[j], V[j], P[j + 1], V[j + 1], Tv, f1, fc, cap, lim)
    if not ok or (clear and not phases_clear(P[j], V[j], q, Tv, wp, lim)):
        return math.inf
    out[:, :] = q
    return Tv


@compiled
def _velocity_ok(k: int, wp: Waypoints, lim: Limits, off, V) -> bool:
    """Waypoint k's velocity within its speed limit, and a gate's at least vmin along its
    crossing direction with its straight pass over the depth inside the window."""
    s = math.sqrt(V[k, 0] ** 2 + V[k, 1] ** 2 + V[k, 2] ** 2)
    if s > 0.999 * waypoint_cap(k, wp, lim):
        return False
    if wp.kind[k] != KIND_GATE:
        return True
    f = wp.frame[k]
    along = wp.cross[k] * (V[k, 0] * f[1, 0] + V[k, 1] * f[1, 1] + V[k, 2] * f[1, 2])
    return along >= lim.vmin and _in_window(k, wp, off, V)


@compiled
def _moved_cost(k: int, wp: Waypoints, lim: Limits, off, P, V, T, clear, qa, qb) -> float:
    """The weighted time of waypoint k's two segments as P, V, off now hold it (inf outside
    its limits or window, or where a segment kept clear meets a grown part); phases into qa, qb."""
    if not _velocity_ok(k, wp, lim, off, V):
        return math.inf
    if wp.half[k] > 0.0 and (abs(off[k, 0]) > wp.half[k] or abs(off[k, 1]) > wp.half[k]):
        return math.inf
    ta = _vector_time(k - 1, P, V, 1.05 * T[k - 1], wp, lim, False, qa)
    base = wp.weight[k - 1] * T[k - 1] + wp.weight[k] * T[k]
    if wp.weight[k - 1] * ta + wp.weight[k] * DESCENT_REACH * T[k] >= base:
        return math.inf  # the second segment would have to shrink further than a step does
    tb = _vector_time(k, P, V, 1.05 * T[k], wp, lim, False, qb)
    c = wp.weight[k - 1] * ta + wp.weight[k] * tb
    if not math.isfinite(c):
        return c
    if clear[k - 1] and not phases_clear(P[k - 1], V[k - 1], qa, ta, wp, lim):
        return math.inf
    if clear[k] and not phases_clear(P[k], V[k], qb, tb, wp, lim):
        return math.inf
    qa[0, 4] = ta  # the durations ride along (phase t2 is recomputed below)
    qb[0, 4] = tb
    return c


@compiled
def vector_descent(wp: Waypoints, lim: Limits, off, P, V, T, ph, use, sweeps: int):
    """Compass steps of the searched waypoints' velocities and crossing points under the
    two-phase vector model: each waypoint whose two segments may both be (`use`) moves its
    velocity along an axis, or its crossing point inside its window, where the two segments'
    weighted time drops (a segment still on its box profile goes over to the vector one when
    that pays: up to 5 % longer itself), within its limits (a gate's crossing speed and
    straight pass over its depth), the segments kept as clear as before (a segment whose
    samples miss the grown parts keeps missing them). Returns new (P, V, T, ph, off)."""
    n = len(wp.kind)
    clear = np.zeros(n - 1, dtype=np.bool_)
    for j in range(n - 1):
        clear[j] = use[j] and phases_clear(P[j], V[j], ph[j], T[j], wp, lim)
    P2, V2, T2, ph2, off2 = P.copy(), V.copy(), T.copy(), ph.copy(), off.copy()
    qa, qb = np.empty((3, 5)), np.empty((3, 5))
    step = np.full(n, DESCENT_STEP)
    move = np.empty(n)
    for k in range(n):
        move[k] = 0.25 * wp.half[k]
    last = np.zeros(n, dtype=np.int64)  # the move that last paid, tried first
    for _ in range(sweeps):
        for k in range(1, n - 1):
            if fixed(k, wp) or not use[k - 1] or not use[k] or wp.kind[k + 1] == KIND_FREE:
                continue
            if step[k] < DESCENT_MIN and move[k] < MOVE_MIN:
                continue
            base = wp.weight[k - 1] * T2[k - 1] + wp.weight[k] * T2[k]
            moved_v = moved_p = False
            for r in range(DESCENT_MOVES):
                d = (last[k] + r) % DESCENT_MOVES
                vel_move = d < 6 or d >= 10
                if (vel_move and step[k] < DESCENT_MIN) or (not vel_move and move[k] < MOVE_MIN):
                    continue
                sgn = 1.0 if d % 2 == 0 else -1.0
                old_v = V2[k].copy()
                old_p = P2[k].copy()
                if d < 6:
                    V2[k, d // 2] = old_v[d // 2] + sgn * step[k]
                elif d >= 10:  # along the velocity: its speed, its direction kept
                    s = math.sqrt(old_v[0] ** 2 + old_v[1] ** 2 + old_v[2] ** 2)
                    if s < 1e-9:
                        continue
                    for i in range(3):
                        V2[k, i] = old_v[i] * (1.0 + sgn * step[k] / s)
                else:
                    a = (d - 6) // 2
                    old = off2[k, a]
                    off2[k, a] = old + sgn * move[k]
                    P2[k] = position(k, wp, off2)
                c = _moved_cost(k, wp, lim, off2, P2, V2, T2, clear, qa, qb)
                if c < base - 1e-5:
                    T2[k - 1], T2[k] = qa[0, 4], qb[0, 4]
                    ph2[k - 1], ph2[k] = qa, qb
                    for i in range(3):  # every axis ends its last phase at the duration
                        ph2[k - 1, i, 4] = T2[k - 1] - ph2[k - 1, i, 1] - ph2[k - 1, i, 2]
                        ph2[k, i, 4] = T2[k] - ph2[k, i, 1] - ph2[k, i, 2]
                    moved_v, moved_p = vel_move, not vel_move
                    last[k] = d
                    break
                if vel_move:
                    V2[k] = old_v
                else:
                    off2[k, (d - 6) // 2] = old
                    P2[k] = old_p
            step[k] = step[k] * 1.5 if moved_v else step[k] * 0.5
            move[k] = move[k] * 1.5 if moved_p else move[k] * 0.5
    return P2, V2, T2, ph2, off2
