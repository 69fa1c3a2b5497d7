"""The compiled point-mass racing line: per-axis bang-bang segments between crossing points.

The idea is Romero, Penicka and Scaramuzza's ("Time-Optimal Online Replanning for Agile
Quadrotor Flight", RA-L 2022): between consecutive waypoints (the start, each gate's crossing
point, the end) every axis flies its own time-optimal double-integrator profile (accelerate,
coast at the speed limit, brake: closed form), the segment takes as long as its slowest axis,
and the other axes are re-timed to finish with it. What is searched is only the crossing point
inside each gate's opening, the crossing velocity, and how each segment shares the limits
between the axes.

Limits. The axes get a box of accelerations [-alpha, alpha] per segment whose corners lie in
the vehicle's set (|a| <= a_max, |a + g e_z| <= thrust, lean from vertical <= max_tilt) and a
box of velocities [-beta, beta] with corners on |v| = v_max, so every instant of the line
keeps every limit (both sets are convex). How each segment splits its boxes between the axes
(two angles each for alpha and beta) is searched with the crossings.

The search is a compass search (each variable stepped both ways, the step grown on success
and halved on failure) on the lap time, with every variable's effect confined to the one to
three segments it touches: one sweep over ~60 variables costs a few hundred closed forms.

Everything here is compiled (`collision.compiled`); `planners.racing_fast_line` shapes the
result into a flyable trajectory.
"""

from __future__ import annotations

import math

import numpy as np

from collision.compiled import compiled

GRAVITY = 9.81
KIND_START, KIND_GATE, KIND_PASS, KIND_END, KIND_FREE = 0, 1, 2, 3, 4
ANGLE_LO, ANGLE_HI = 0.02, 0.5 * math.pi - 0.02  # an axis never gets nothing (or all)
PENALTY = 1e3  # s per m/s a crossing is slower than the minimum gate speed
BETA_FLOOR = 0.1  # of v_max added to every axis of a segment's velocity box shape
GAP_WEIGHT = 10.0  # s of cost per s a segment lies inside an axis's gap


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
    if v0 <= 0.0 or v1 <= 0.0 or dx <= 0.0 or A <= 0.0:
        return none
    s = 0.5 * (v0 * v0 + v1 * v1) - A * dx
    if s <= 0.0:  # it can stop within dx: any longer duration waits at a lower speed
        return none
    r = math.sqrt(s)
    if r > min(v0, v1):  # no direct profile at all: the minimum already backs up
        return none
    lo = (v0 + v1 - 2 * r) / A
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
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if axis_min(dx, v0, v1, mid, V)[0] > T:
            lo = mid
        else:
            hi = mid
    r = axis_min(dx, v0, v1, hi, V)
    if not math.isfinite(r[0]) or abs(r[0] - T) > 1e-6 * max(1.0, T):
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    # the remainder (< 1e-6 s) goes to the coast or the last phase
    if r[3] > 0.0:
        return True, r[1], r[2], max(0.0, T - r[2] - r[5]), r[4], r[5]
    return True, r[1], r[2], 0.0, r[4], max(0.0, T - r[2])


@compiled
def octant(theta: float, phi: float):
    """A unit vector with positive components from two angles in [0, pi/2]."""
    return (
        math.cos(theta) * math.cos(phi),
        math.sin(theta) * math.cos(phi),
        math.sin(phi),
    )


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


@compiled
def waypoint_state(
    k: int,
    x: np.ndarray,
    kind: np.ndarray,
    var: np.ndarray,
    pos0: np.ndarray,
    frame: np.ndarray,
    half: np.ndarray,
    cross: np.ndarray,
    vmin: float,
    vfix: np.ndarray,
    beta_lo: np.ndarray,
):
    """Position, velocity and the crossing-speed shortfall of waypoint k. `beta_lo` (3,) is the
    velocity box it must sit in (the smaller of its two segments')."""
    p = pos0[k].copy()
    v = vfix[k].copy()
    short = 0.0
    o = var[k]
    if kind[k] == KIND_GATE:
        # entry and exit offsets where the frame's depth begins and ends, and the speed
        # along the normal: a straight pass through the frame, inside the opening
        h, depth = half[k, 0], max(half[k, 1], 1e-6)
        iu = min(max(x[o], -h), h)
        xu = min(max(x[o + 1], -h), h)
        iw = min(max(x[o + 2], -h), h)
        xw = min(max(x[o + 3], -h), h)
        sn = max(x[o + 4], 0.0)
        ru, rw = (xu - iu) / (2 * depth), (xw - iw) / (2 * depth)
        scale = 1.0
        for i in range(3):
            p[i] += 0.5 * (iu + xu) * frame[k, 0, i] + 0.5 * (iw + xw) * frame[k, 2, i]
            v[i] = sn * (cross[k] * frame[k, 1, i] + ru * frame[k, 0, i] + rw * frame[k, 2, i])
        for i in range(3):  # into the velocity box, keeping the direction
            if abs(v[i]) > beta_lo[i]:
                scale = min(scale, beta_lo[i] / abs(v[i]))
        for i in range(3):
            v[i] *= scale
        short = max(0.0, vmin - sn * scale)
    elif kind[k] == KIND_PASS:
        if half[k, 0] > 0.0:
            ou = min(max(x[o], -half[k, 0]), half[k, 0])
            ow = min(max(x[o + 1], -half[k, 0]), half[k, 0])
            for i in range(3):
                p[i] += ou * frame[k, 0, i] + ow * frame[k, 2, i]
            o += 2
        scale = 1.0
        for i in range(3):
            v[i] = x[o + i]
            if abs(v[i]) > beta_lo[i]:
                scale = min(scale, beta_lo[i] / abs(v[i]))
        for i in range(3):
            v[i] *= scale
    return p, v, short


@compiled
def raw_velocity(k, x, kind, var, frame, half, cross, vfix, lim) -> np.ndarray:
    """Waypoint k's velocity as its variables say, before it is fitted into the boxes."""
    v = vfix[k].copy()
    o = var[k]
    if kind[k] == KIND_GATE:
        h, depth = half[k, 0], max(half[k, 1], 1e-6)
        iu, xu = min(max(x[o], -h), h), min(max(x[o + 1], -h), h)
        iw, xw = min(max(x[o + 2], -h), h), min(max(x[o + 3], -h), h)
        sn = max(x[o + 4], 0.0)
        ru, rw = (xu - iu) / (2 * depth), (xw - iw) / (2 * depth)
        for i in range(3):
            v[i] = sn * (cross[k] * frame[k, 1, i] + ru * frame[k, 0, i] + rw * frame[k, 2, i])
    elif kind[k] == KIND_PASS:
        if half[k, 0] > 0.0:
            o += 2
        for i in range(3):
            v[i] = min(max(x[o + i], -lim[1]), lim[1])
    return v


@compiled
def segment_limits(j, x, kind, var, svar, pos0, frame, half, cross, vfix, lim):
    """(alpha, beta) boxes of segment j: lim = (a_max, v_max, thrust, tan_tilt, soft).
    alpha: the searched share of the accelerations; beta: a box with corners on |v| = v_max
    shaped like the larger of its ends' velocities per axis (so both fit when they can)."""
    o = svar[j]
    wx, wy, wz = octant(x[o], x[o + 1])
    s = box_scale(wx, wy, wz, lim[0], lim[2], lim[3])
    alpha = np.array([s * wx, s * wy, s * wz])
    v0 = raw_velocity(j, x, kind, var, frame, half, cross, vfix, lim)
    v1 = raw_velocity(j + 1, x, kind, var, frame, half, cross, vfix, lim)
    m = np.empty(3)
    c = np.empty(3)
    for i in range(3):
        c[i] = pos0[j + 1, i] - pos0[j, i]
    cn = max(math.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]), 1e-9)
    for i in range(3):  # the ends' speeds and the cruise along the chord
        m[i] = max(max(abs(v0[i]), abs(v1[i])), lim[1] * abs(c[i]) / cn) + BETA_FLOOR * lim[1]
    norm = math.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
    beta = np.array([lim[1] * m[0] / norm, lim[1] * m[1] / norm, lim[1] * m[2] / norm])
    return alpha, beta


@compiled
def velocity_box(k, n_wp, x, kind, var, svar, pos0, frame, half, cross, vfix, lim) -> np.ndarray:
    """The box waypoint k's velocity must sit in: the smaller of its segments' boxes."""
    b = np.full(3, lim[1])
    for j in (k - 1, k):
        if 0 <= j < n_wp - 1:
            beta = segment_limits(j, x, kind, var, svar, pos0, frame, half, cross, vfix, lim)[1]
            for i in range(3):
                b[i] = min(b[i], beta[i])
    return b


@compiled
def segment_time(
    j: int,
    x: np.ndarray,
    kind: np.ndarray,
    var: np.ndarray,
    svar: np.ndarray,
    pos0: np.ndarray,
    frame: np.ndarray,
    half: np.ndarray,
    cross: np.ndarray,
    vfix: np.ndarray,
    lim: np.ndarray,
    vmin: float,
    search_cost: bool,
):
    """(time of segment j, penalty): the slowest axis's minimum time, pushed past any axis's
    gap; with `search_cost` not pushed, the penalty growing with the depth into the gap (a
    continuous cost the search can descend), plus the crossing speed's shortfall."""
    n_wp = len(kind)
    alpha, beta = segment_limits(j, x, kind, var, svar, pos0, frame, half, cross, vfix, lim)
    p0, v0, _ = waypoint_state(
        j,
        x,
        kind,
        var,
        pos0,
        frame,
        half,
        cross,
        vmin,
        vfix,
        velocity_box(j, n_wp, x, kind, var, svar, pos0, frame, half, cross, vfix, lim),
    )
    p1, v1, short = waypoint_state(
        j + 1,
        x,
        kind,
        var,
        pos0,
        frame,
        half,
        cross,
        vmin,
        vfix,
        velocity_box(j + 1, n_wp, x, kind, var, svar, pos0, frame, half, cross, vfix, lim),
    )
    T = 0.0
    soft = 0.0
    p_soft = lim[4]
    for i in range(3):
        if kind[j + 1] == KIND_FREE:  # brake to rest anywhere
            t = abs(v0[i]) / alpha[i] if alpha[i] > 0 else (0.0 if v0[i] == 0 else math.inf)
        else:
            t = axis_min(p1[i] - p0[i], v0[i], v1[i], alpha[i], beta[i])[0]
        T = max(T, t)
        if p_soft > 0.0 and T > 0.0:
            soft += t**p_soft
    pen = PENALTY * short
    if search_cost and p_soft > 0.0 and T > 0.0 and math.isfinite(T):
        # a smooth max: every axis's time counts a little, so a step of one variable (a
        # velocity, a share) that helps a slack axis is not flat
        pen += soft ** (1.0 / p_soft) - T
    if kind[j + 1] != KIND_FREE:  # no axis may be asked for a duration it cannot take
        if search_cost:  # the search sees how deep into a gap T is, not the jump past it
            for i in range(3):
                lo, hi = axis_gap(p1[i] - p0[i], v0[i], v1[i], alpha[i], beta[i])
                if lo < T < hi:
                    pen += GAP_WEIGHT * (T - lo)
            return T, pen
        for _ in range(3):
            for i in range(3):
                lo, hi = axis_gap(p1[i] - p0[i], v0[i], v1[i], alpha[i], beta[i])
                if lo < T < hi:
                    T = hi * (1 + 1e-9) + 1e-12
    return T, pen


@compiled
def _cost(j: int, x, kind, var, svar, pos0, frame, half, cross, vfix, lim, vmin, weight):
    T, pen = segment_time(j, x, kind, var, svar, pos0, frame, half, cross, vfix, lim, vmin, True)
    return weight[j] * T + pen


@compiled
def search(
    x: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    step: np.ndarray,
    dep_lo: np.ndarray,
    dep_hi: np.ndarray,
    kind: np.ndarray,
    var: np.ndarray,
    svar: np.ndarray,
    pos0: np.ndarray,
    frame: np.ndarray,
    half: np.ndarray,
    cross: np.ndarray,
    vfix: np.ndarray,
    lim: np.ndarray,
    vmin: float,
    weight: np.ndarray,
    sweeps: int,
    tol: float,
) -> int:
    """Compass search on x in place (bounds lo..hi); variable i changes segments
    dep_lo[i]..dep_hi[i] only. Returns the sweeps made."""
    n_seg = len(kind) - 1
    cost = np.empty(n_seg)
    for j in range(n_seg):
        cost[j] = _cost(j, x, kind, var, svar, pos0, frame, half, cross, vfix, lim, vmin, weight)
    done = 0
    for _ in range(sweeps):
        done += 1
        for i in range(len(x)):
            a, b = dep_lo[i], dep_hi[i]
            base = 0.0
            for j in range(a, b + 1):
                base += cost[j]
            old = x[i]
            moved = False
            for sgn in (1.0, -1.0):
                xi = min(max(old + sgn * step[i], lo[i]), hi[i])
                if xi == old:
                    continue
                x[i] = xi
                new = 0.0
                trial = np.empty(b - a + 1)
                for j in range(a, b + 1):
                    trial[j - a] = _cost(
                        j, x, kind, var, svar, pos0, frame, half, cross, vfix, lim, vmin, weight
                    )
                    new += trial[j - a]
                if new < base - 1e-12:
                    for j in range(a, b + 1):
                        cost[j] = trial[j - a]
                    moved = True
                    break
                x[i] = old
            step[i] = step[i] * 1.6 if moved else step[i] * 0.5
        if step.max() < tol:
            break
    return done


@compiled
def profiles(
    x: np.ndarray,
    kind: np.ndarray,
    var: np.ndarray,
    svar: np.ndarray,
    pos0: np.ndarray,
    frame: np.ndarray,
    half: np.ndarray,
    cross: np.ndarray,
    vfix: np.ndarray,
    lim: np.ndarray,
    vmin: float,
):
    """The line: waypoint positions and velocities (n, 3), segment times (n-1,), and each
    segment's per-axis phases (n-1, 3, 5: a1, t1, tc, a2, t2); ok False if an axis could not
    be re-timed (the segment is stretched until it can)."""
    n_wp = len(kind)
    P, Vel = np.zeros((n_wp, 3)), np.zeros((n_wp, 3))
    for k in range(n_wp):
        p, v, _ = waypoint_state(
            k,
            x,
            kind,
            var,
            pos0,
            frame,
            half,
            cross,
            vmin,
            vfix,
            velocity_box(k, n_wp, x, kind, var, svar, pos0, frame, half, cross, vfix, lim),
        )
        P[k], Vel[k] = p, v
    T = np.zeros(n_wp - 1)
    ph = np.zeros((n_wp - 1, 3, 5))
    ok = True
    for j in range(n_wp - 1):
        alpha, beta = segment_limits(j, x, kind, var, svar, pos0, frame, half, cross, vfix, lim)
        Tj = segment_time(j, x, kind, var, svar, pos0, frame, half, cross, vfix, lim, vmin, False)[
            0
        ]
        if kind[j + 1] == KIND_FREE:
            for i in range(3):
                t = abs(Vel[j, i]) / alpha[i] if alpha[i] > 0 else 0.0
                a = -math.copysign(alpha[i], Vel[j, i]) if t > 0 else 0.0
                ph[j, i] = (a, t, 0.0, 0.0, Tj - t)  # brake, then rest
                P[j + 1, i] = P[j, i] + Vel[j, i] * t + 0.5 * a * t * t
            T[j] = Tj
            continue
        good = False
        for _ in range(200):
            good = True
            for i in range(3):
                r = axis_sync(
                    P[j + 1, i] - P[j, i], Vel[j, i], Vel[j + 1, i], alpha[i], beta[i], Tj
                )
                if not r[0]:
                    good = False
                    break
                ph[j, i] = (r[1], r[2], r[3], r[4], r[5])
            if good:
                break
            Tj *= 1.005
        ok = ok and good
        T[j] = Tj
    return P, Vel, T, ph, ok
