"""Where the racing line's added waypoints (windows) go: the plan's corners where a
section's straight line is blocked, the repairs' windows on the plan's spline pushed off
the part they cut, windows across an opening the route passes back through, a missed
gate's approach points."""

from __future__ import annotations

import math

import numpy as np

from collision.gates import (
    free_opening,
    gate_crossings,
)
from collision.world import World
from planners.motion import racing_fast as rf
from planners.motion.clearance import min_clearance, part_distances
from planners.motion.corridor import nearest_points
from planners.motion.curve import Trajectory
from planners.motion.racing_point_mass import (
    WINDOW_SLACK,
    PointMassLine,
    _frame_depth,
    _guide_sections,
    _Waypoint,
    shaping_shift,
)
from planners.motion.racing_sensing import guide_time, order_passes
from planners.motion.racing_shaping import _pm_states
from planners.motion.racing_types import RacingOptions

WINDOW_PUSH = 0.12  # m beyond the margins a repair's window is moved out from the part
MAX_WINDOW = 0.4  # m: half-width of a window at most
CORNER_PUSH = 0.12  # m beyond the margins a plan's corner is moved out from its part
CORNER_WINDOW = 0.1  # m: half-width of a window round a corner of the plan at most


MIN_WAYPOINT_GAP = 0.25  # m: a repair nearer an added waypoint narrows it instead
# ... if the cut is within this (plus the window's half width) of it: a cut further off is not
# that window's doing (measured: lsy-level2's line narrowed a window 0.17 m from a cut 8 times)
NARROW_REACH = 0.2  # m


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


def window_frame(vel) -> np.ndarray:
    """A window's frame across `vel`: (u level sideways, n along vel, w = n x u)."""
    n = np.asarray(vel, float) / max(float(np.linalg.norm(vel)), 1e-9)
    u = np.cross([0.0, 0.0, 1.0], n)
    u = u / np.linalg.norm(u) if np.linalg.norm(u) > 1e-6 else np.array([1.0, 0.0, 0.0])
    return np.array([u, n, np.cross(n, u)])


def room_half(point, world: World, keep: float, widest: float = math.inf) -> float:
    """The half width of a square window at `point` that keeps `keep` from every part (its
    corners reach sqrt(2) times as far), `widest` at most."""
    clear = float(min_clearance(np.asarray(point, float)[None, :], world.parts)[0])
    return min(widest, max(0.0, (clear - keep) / math.sqrt(2.0)))


def _place(waypoints, section, point, vel, world, keep, widest=MAX_WINDOW) -> _Waypoint:
    """A window at `point` across `vel`, inserted in section order along the line (and
    returned)."""
    frame = window_frame(vel)
    half = room_half(point, world, keep, widest)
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
    frame = window_frame(vel)
    half = room_half(point, world, keep)
    # start from the line as it flies there, moved into the window
    here, v_here, _ = _pm_states(line, np.array([t_pm]), np.array([t_pm]))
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


def _guide_ordered(waypoints, at: int, section: int, t: float, guide: Trajectory) -> int:
    """Where a repair's window at guide time `t` goes, from index `at` (after the segment it
    mends): moved past the section's pass windows on the wrong side of it, so the windows stay
    in the plan's order. The guide point nearest a cut may lie beyond a window already there
    (the points near that window are not taken): inserted before it, the line would fly out
    and back (measured on lsy level 2: a 6.3 s lap whose repairs ran out at gate 1)."""

    cache: dict = {}

    def passes(k: int) -> bool:
        return waypoints[k].kind == rf.KIND_PASS and waypoints[k].section == section

    while at > 1 and passes(at - 1) and guide_time(waypoints[at - 1], guide, cache) > t:
        at -= 1
    while at < len(waypoints) and passes(at) and guide_time(waypoints[at], guide, cache) < t:
        at += 1
    return at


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
