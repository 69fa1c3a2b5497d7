"""A racing line that can still be corrected: speed zones round the gates not yet seen.

A minimum-time line through a gate whose true pose is unknown crosses the nominal opening at
speed; the true one is seen only when the drone comes within `sensor_range` of it, a few
tenths of a second before, too late to turn (lsy level 2 with such lines: 50 % success). Here
the line keeps, inside the zone where an unseen gate may be seen, below the speed at which a
re-solve started when it is seen (after the replan's latency) can still reach any opening the
gate's pose bounds allow, and it crosses near the nominal opening's centre. Outside the zones
it races. Once the gate is seen the replan re-solves the line through the true opening, with
no zone there (`experiments.flight.sensing.Replanner`).

The cap of one gate: the lateral shift its opening may need, delta = the position bound
projected on the opening's axes (u: x and y; w: z) plus the narrowed crossing, less the true
opening's half window. At the sighting the drone is `sensor_range` from the true centre (less
the half window: `reach`); it flies on at its speed v for the latency, then the re-solved line
may brake (at `BRAKE_SHARE` of a_max, not below the gates' least speed) and shift sideways at
once (at `LATERAL_SHARE`: the two within a_max); the cap is the highest v whose time to the
gate still holds the bang-bang shift, 2 sqrt(delta / a_lat). The zone reaches as far out as
the gate may be seen: `sensor_range` plus the horizontal bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from collision.gates import free_opening
from collision.track import Track

__all__ = [
    "SpeedZone",
    "correctable_zones",
    "zone_entries",
    "apply_zones",
    "line_passes",
    "anchor_entries",
    "order_passes",
]

CENTRE_HALF = 0.03  # m: the half window an unseen gate's crossing keeps round its centre
LATERAL_SHARE = 0.6  # of a_max the sideways shift of a correction may use
# of a_max its braking may use. 0.8 would leave the two within a_max (0.6^2 + 0.8^2 = 1), but
# the re-solved line (boxes per axis, windows, repairs) does not brake and shift that hard at
# once: lsy level 2 under a fixed 0.05 s, 100 trials, 0.8 gave 94 of 100 at 4.707 s, a
# quarter of the re-solves after gate 1 was seen cutting its frame; 0.5 (caps 2.5 -> 2.1 m/s)
# 98 of 100 at 4.656 s, and 0.4 / 0.6 96 and 95 of 100 at 4.82 / 4.80 s
BRAKE_SHARE = 0.5
CONTROL_STEP_S = 0.02  # s: the replan's start is this much ahead too (a control step, 50 Hz)
CAP_FLOOR = 0.8  # m/s: a cap never lower


@dataclass(frozen=True)
class SpeedZone:
    """Within `radius` (horizontally) of `centre`, on the way to gate `gate_id`, the line keeps
    below `cap` m/s and crosses the gate within `half` of its centre."""

    gate_id: int
    centre: tuple[float, float, float]
    radius: float
    cap: float
    half: float = CENTRE_HALF


def correctable_zones(
    track: Track,
    gate_ids,
    latency_s: float,
    a_max: float,
    *,
    shrink: float = 0.0,
    min_speed: float = 0.3,
) -> tuple[SpeedZone, ...]:
    """The zones of `gate_ids` (gates of `track`, nominal poses, not yet seen) whose pose is
    uncertain. `latency_s`: the replan's latency; `shrink`: what the line's window keeps inside
    the free opening besides the margins (its own margin and shaping); `min_speed`: the
    gates' least crossing speed."""
    index = {g.id: i for i, g in enumerate(track.gates)}
    sensor = track.uncertainty.sensor_range
    out = []
    for gid in gate_ids:
        b = track.uncertainty.gate(index[gid])
        if b.exact:
            continue
        gate = track.gate(gid)
        u, _, w = np.asarray(gate.frame, dtype=float)
        bx, by, bz = (b.largest(a) for a in range(3))
        true_half = max(0.0, free_opening(gate, track.margins) / 2 - shrink)
        # (the yaw bound turns the opening, which the crossing's cone absorbs: not counted)
        du = bx * abs(u[0]) + by * abs(u[1])
        dw = bz * abs(w[2]) + bx * abs(w[0]) + by * abs(w[1])
        delta = max(0.0, max(du, dw) + CENTRE_HALF - true_half)
        shift_s = 2.0 * math.sqrt(delta / (LATERAL_SHARE * a_max))
        reach = max(sensor - true_half, 0.0)
        cap = correctable_speed(reach, latency_s + CONTROL_STEP_S, shift_s, BRAKE_SHARE * a_max,
                                min_speed)  # fmt: skip
        radius = sensor + math.hypot(bx, by)
        out.append(SpeedZone(gid, tuple(float(c) for c in gate.center), radius, cap))
    return tuple(out)


def time_to_cover(reach: float, v: float, brake: float, v_low: float) -> float:
    """The longest time a point mass at speed v takes over `reach` braking at `brake`, not
    below `v_low` (inf if it may stop: v_low 0)."""
    if v <= v_low:
        return reach / v if v > 0 else math.inf
    stop = (v * v - v_low * v_low) / (2 * brake)
    if stop <= reach:
        rest = reach - stop
        return (v - v_low) / brake + (rest / v_low if v_low > 0 else math.inf)
    return (v - math.sqrt(max(0.0, v * v - 2 * brake * reach))) / brake


def correctable_speed(
    reach: float, wait_s: float, shift_s: float, brake: float, v_low: float
) -> float:
    """The highest speed (at least `CAP_FLOOR`) from which, `reach` metres before the gate,
    flying on for `wait_s` and then braking still leaves `shift_s` for the sideways shift."""

    def enough(v: float) -> bool:
        rest = reach - v * wait_s
        return rest > 0 and time_to_cover(rest, v, brake, min(v_low, v)) >= shift_s

    lo, hi = 0.0, 50.0
    if enough(hi):
        return hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if enough(mid) else (lo, mid)
    return max(CAP_FLOOR, lo)


def _horizontal(p, centre) -> float:
    return float(math.hypot(p[0] - centre[0], p[1] - centre[1]))


ZONE_NEAR_S = 0.2  # s of the start's speed within which a zone's window is crossed along it
ZONE_ROOM = 0.04  # m a zone's window keeps beyond the line's clearance (a room to cross in)
ZONE_SLIDE_M = 0.35  # m along the guide its window may slide from where the guide enters


def zone_entries(guide, order, zones, parts=(), keep: float = 0.0, brake: float = math.inf):
    """(section, point, velocity) where `guide` (the plan's spline, its gates in `order`)
    enters each zone on the way to the zone's gate; none where it starts inside. With
    `parts`, where the entry has less than `keep` + ZONE_ROOM of clearance (the guide
    squeezing through a gate's opening there: lsy level 2 flies back through gate 3 on its way
    to gate 4, where gate 4's zone begins), the nearest guide point within ZONE_SLIDE_M that
    has it, an earlier one if there is (the cap then starts sooner, never later, than the
    zone: `apply_zones`): a window with no room pins the line against the frame, and the
    repairs only narrow it.

    From a start in flight (section 0), an entry nearer than the start's speed can brake to
    the cap in (at `brake`, m/s^2) moves on to that distance ((section, None, None) if the
    section ends first: the zone starts at the start, whose cap is its speed), and one within
    `ZONE_NEAR_S` of its speed is crossed along the start's velocity, at the cap. Across the
    guide's own direction there, 4 cm ahead of a start at 2.6 m/s, no velocity the boxes per
    axis allow was reached in time but rest: the line overshot the window and flew back to it
    (lsy level 2, at pole 1's sighting: 0.85 s of lap)."""
    from planners.motion.clearance import part_distances

    times = np.array([0.0, *guide.gate_times], dtype=float)
    v0 = float(np.linalg.norm(guide.states(np.zeros(1))[1][0]))
    out = []
    for z in zones:
        if z.gate_id not in order:
            continue
        k = list(order).index(z.gate_id)
        t = np.linspace(times[k], times[k + 1], 200)
        p, v, _ = guide.states(t)
        d = np.hypot(p[:, 0] - z.centre[0], p[:, 1] - z.centre[1])
        inside = np.nonzero(d <= z.radius)[0]
        if len(inside) == 0 or inside[0] == 0:
            continue
        q = int(inside[0])
        along = None  # a window near the start is crossed along the start's velocity
        if k == 0:
            run = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
            slow = min(v0, z.cap)
            stop = (v0 * v0 - slow * slow) / (2.0 * brake)  # to brake to the cap in
            if run[q] < stop:
                far = np.nonzero(run >= stop)[0]
                if len(far) == 0 or far[0] >= len(p) - 1:
                    out.append((k, None, None))
                    continue
                q = int(far[0])
            if run[q] < v0 * ZONE_NEAR_S:
                along = v[0] * (slow / max(v0, 1e-9))
        if len(parts):
            q = _roomy(p, q, part_distances(p, parts).min(axis=1), keep + ZONE_ROOM)
        out.append((k, p[q].copy(), (v[q] if along is None else along).copy()))
    return out


def _roomy(p: np.ndarray, q: int, clear: np.ndarray, room: float) -> int:
    """The index of the path `p` nearest q before it (within ZONE_SLIDE_M) whose `clear` is
    at least `room`, else the nearest after it; q itself if none is."""
    if clear[q] >= room:
        return q
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    ok = (clear >= room) & (np.abs(arc - arc[q]) <= ZONE_SLIDE_M) & (np.arange(len(p)) > 0)
    before, after = np.nonzero(ok[:q])[0], q + np.nonzero(ok[q:])[0]
    if len(before):
        return int(before[-1])
    return int(after[0]) if len(after) else q


def apply_zones(waypoints, zones) -> None:
    """Set each segment's cap (`vcap` of its first waypoint) from `zones`: a segment ending in
    a zone gate's section and starting within its radius, or at or after the section's zone
    window (`zone`, which may lie a little before the radius: `zone_entries`), is capped (the
    line's start raises its cap to the speed it already has); a zone gate's window narrows to
    the zone's `half`. `waypoints`: racing_line's waypoints (kind, pos, section, gate_id,
    half, offset, vcap, zone)."""
    from planners.motion import racing_fast as rf

    for w in waypoints:
        w.vcap = math.inf
    if not zones:
        return
    gates = [w for w in waypoints if w.kind == rf.KIND_GATE]
    for z in zones:
        mine = [w for w in gates if w.gate_id == z.gate_id]
        if not mine:
            continue
        gate = mine[0]
        if gate.half > z.half:
            gate.half = z.half
            gate.offset = tuple(float(np.clip(o, -z.half, z.half)) for o in gate.offset)
        entered = False
        for j in range(len(waypoints) - 1):
            a, b = waypoints[j], waypoints[j + 1]
            entered = entered or (a.section == gate.section and getattr(a, "zone", False))
            if b.section != gate.section:
                continue
            if not entered and _horizontal(a.pos, z.centre) > z.radius + 1e-6:
                continue
            cap = z.cap
            if a.kind == rf.KIND_START:
                cap = max(cap, 1.001 * float(np.linalg.norm(a.vel)))
            a.vcap = min(a.vcap, cap)


def line_passes(waypoints, P: np.ndarray, order, skip=()) -> tuple:
    """(gate id, x, y, z) of the solved line's pass windows (not those in `skip`, nor past the
    last gate): where it went round what its straight segments cut."""
    from planners.motion import racing_fast as rf

    out = []
    for k, w in enumerate(waypoints):
        if w.kind != rf.KIND_PASS or any(w is s for s in skip) or w.section >= len(order):
            continue
        out.append((int(order[w.section]), *(round(float(x), 6) for x in P[k])))
    return tuple(out)


ANCHOR_GAP = 0.15  # m: an anchor this near a window already there is not added
ANCHOR_OFF = 0.15  # m: nor one this far from the guide (passed already, or another route)


def anchor_entries(guide, order, anchors, waypoints) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(section, point, velocity) of each anchor whose gate is in `order`, near the guide and
    not near a window of `waypoints` already there; the velocity is the guide's nearest
    point's in that section."""
    from planners.motion import racing_fast as rf

    times = np.array([0.0, *guide.gate_times], dtype=float)
    out = []
    for gid, *xyz in anchors:
        if gid not in order:
            continue
        k = list(order).index(gid)
        point = np.asarray(xyz, dtype=float)
        near = [
            w
            for w in waypoints
            if w.kind == rf.KIND_PASS and w.section == k
            and float(np.linalg.norm(w.pos - point)) < ANCHOR_GAP
        ]  # fmt: skip
        if near:
            continue
        t = np.linspace(times[k], times[k + 1], 100)
        p, v, _ = guide.states(t)
        d = np.linalg.norm(p - point, axis=1)
        q = int(np.argmin(d))
        if d[q] <= ANCHOR_OFF:
            out.append((k, point, v[q].copy()))
    return out


def guide_time(w, guide, cache: dict | None = None) -> float:
    """A pass window's place along the guide: its `guide_t` if it has one, else the time of
    the guide's nearest point within its own section (a route that passes a spot twice, out
    through a gate and back past it, has one nearest point per section). `cache`: the
    sections' samples, kept between calls."""
    if getattr(w, "guide_t", None) is not None:
        return float(w.guide_t)
    b = np.array([0.0, *guide.gate_times, guide.duration], dtype=float)
    s = int(min(max(w.section, 0), len(b) - 2))
    cache = {} if cache is None else cache
    if s not in cache:
        t = np.linspace(b[s], b[s + 1], 300)
        cache[s] = (t, guide.states(t)[0])
    t, p = cache[s]
    return float(t[int(np.argmin(np.linalg.norm(p - w.pos, axis=1)))])


def order_passes(waypoints, guide) -> None:
    """The pass windows of each run between gates sorted along the guide, in place: windows
    placed apart (corners, zones, anchors, openings) in path order, by `guide_time`."""
    from planners.motion import racing_fast as rf

    cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def key(w) -> float:
        return guide_time(w, guide, cache)

    i = 0
    while i < len(waypoints):
        j = i
        while j < len(waypoints) and waypoints[j].kind == rf.KIND_PASS:
            j += 1
        if j - i > 1:
            run = waypoints[i:j]
            keys = [key(w) for w in run]
            waypoints[i:j] = [run[q] for _, q in sorted(zip(keys, range(len(run)), strict=True))]
        i = j + 1
