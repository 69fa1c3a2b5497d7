"""A re-solve in flight that searches only what changed since the line being flown.

Cold, a re-solve searches every waypoint's whole grid of velocities for `grid_rounds` rounds:
on lsy level 2 the search was two thirds of a re-solve's CPU and the re-solve missed the
replan's 50 ms wait. The line being flown already crosses most of the same gates and windows
as they still are. Each waypoint is matched to the flown line in route order (level 2 flies
back through gate 3's opening: the same place twice, `nearest_in_order`); where the flown
line still crosses its window the right way (`flown_crossings`) the waypoint keeps that
crossing and velocity, and only the others (the start, a gate seen moved, a window it misses)
and their neighbours are searched (`racing_point_mass.frozen_solve`, `solve_windows`). The line is
then verified and repaired as any other, and a started line that fails is made cold.

Only lines made in flight seed a re-solve (`IN_FLIGHT_ONLY`): the race's first line crosses
the gates where the nominal track has them, and re-solves kept on it came out up to 33 %
slower (lsy level 2's first replans). Deterministic: the flown line is the flight's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.motion.racing_types import METHOD

IN_FLIGHT_ONLY = True  # the race's first line seeds nothing
SEEDED_ROUNDS = 4  # search rounds over what changed (cold: grid_rounds)
SEED_REACH = 0.3  # m: a waypoint farther than this from the flown line is searched
SEED_STEP_S = 0.01  # s between the flown line's samples
# m/s: slower than this the flown line's direction says nothing (the apex of a U-turn, where
# it stops): such a waypoint is searched
SEED_SPEED = 0.3
CROSS_SEARCH = 30  # samples each side of the matched one searched for the window's crossing
FROZEN_REACH = 3  # waypoints each side of a changed one searched again (`solve_windows`)


@dataclass(frozen=True)
class FlownLine:
    """Samples of the racing line flown from the re-solve's start on (its time 0), and the
    time it takes from there to its last gate."""

    t: np.ndarray  # (N,) s
    pos: np.ndarray  # (N, 3)
    vel: np.ndarray  # (N, 3)
    lap: float  # s from the start to its last gate


def _piece_at(traj, t: float):
    """The trajectory alone in charge of `traj`'s reference at `t` (a join's new one once its
    blend is over), or None while two are blended."""
    while hasattr(traj, "new") and hasattr(traj, "t_switch"):  # a JoinedTrajectory
        if t >= traj.t_switch + traj.blend:
            return traj.new
        if t >= traj.t_switch:
            return None
        traj = traj.old
    return traj


def flown_line(traj, t0: float) -> FlownLine | None:
    """The line `traj` flies from `t0` on, sampled, or None when the reference there is not a
    racing line made in flight (the spline, a blend, the race's first line): nothing to keep."""
    piece = _piece_at(traj, t0)
    if piece is None or getattr(piece, "method", "") != METHOD:
        return None
    if IN_FLIGHT_ONLY and (piece.info or {}).get("status") != "solved (in flight)":
        return None
    t_end = float(traj.duration)
    last = float(traj.gate_times[-1]) if len(traj.gate_times) else t_end
    if t_end <= t0 or last <= t0:
        return None
    t = np.arange(t0, t_end, SEED_STEP_S)
    pos, vel, _ = traj.states(t)
    return FlownLine(t - t0, np.asarray(pos, float), np.asarray(vel, float), last - t0)


def nearest_in_order(points: np.ndarray, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each of `points` (K, 3) in order, a sample index of `samples` (N, 3), the indices
    non-decreasing, with the least sum of distances (a route passing a place twice matches
    each pass to its own waypoint); (indices (K,), distances (K,))."""
    d = np.linalg.norm(points[:, None, :] - samples[None, :, :], axis=2)  # (K, N)
    k, n = d.shape
    cost = np.empty_like(d)
    arg = np.empty((k, n), dtype=np.int64)  # the best index <= i of the row before
    cost[0] = d[0]
    for r in range(1, k):
        best = np.minimum.accumulate(cost[r - 1])
        # where the running minimum was taken
        idx = np.arange(n)
        at = np.where(cost[r - 1] == best, idx, 0)
        arg[r] = np.maximum.accumulate(at)
        cost[r] = d[r] + best
    out = np.empty(k, dtype=np.int64)
    out[-1] = int(np.argmin(cost[-1]))
    for r in range(k - 1, 0, -1):
        out[r - 1] = arg[r, out[r]]
    return out, d[np.arange(k), out]


def flown_crossings(waypoints: list, flown: FlownLine, v_max: float, vmin: float) -> list[bool]:
    """Which waypoints the flown line still serves as they are: it crosses the waypoint's
    window (its plane, within the half width, near the sample matched in route order), and a
    gate's the right way, at least `vmin` along its normal, its drift over the frame's depth
    inside the opening. Those get the flown crossing (`offset`) and velocity (`solved`); the
    others (a gate seen moved, a window the flown line misses) are left unsolved."""
    from planners.motion import racing_fast as rf

    ok = [False] * len(waypoints)
    free = [k for k, w in enumerate(waypoints) if w.kind in (rf.KIND_GATE, rf.KIND_PASS)]
    if not free or len(flown.t) < 2:
        return ok
    idx, dist = nearest_in_order(np.array([waypoints[k].pos for k in free]), flown.pos)
    for k, i, gap in zip(free, idx, dist, strict=True):
        w = waypoints[k]
        if gap > SEED_REACH:
            continue
        c, f = np.asarray(w.pos, float), np.asarray(w.frame, float)
        s = (flown.pos - c) @ f[1]
        lo, hi = max(0, int(i) - CROSS_SEARCH), min(len(s) - 1, int(i) + CROSS_SEARCH)
        sign = np.nonzero(s[lo:hi] * s[lo + 1 : hi + 1] <= 0.0)[0] + lo
        if not len(sign):
            continue
        j = int(sign[np.argmin(np.abs(sign - i))])
        a = s[j] / (s[j] - s[j + 1]) if s[j] != s[j + 1] else 0.0
        point = flown.pos[j] + a * (flown.pos[j + 1] - flown.pos[j])
        vel = flown.vel[j] + a * (flown.vel[j + 1] - flown.vel[j])
        u, _, v = f @ (point - c)
        vu, vd, vw = f @ vel
        speed = float(np.linalg.norm(vel))
        if speed < SEED_SPEED or speed >= 0.999 * v_max or w.half <= 0.0:
            continue
        if abs(u) > w.half or abs(v) > w.half:
            continue
        if w.kind == rf.KIND_GATE:
            vd *= w.cross
            if vd < vmin or abs(u) + w.depth * abs(vu) / vd > w.half:
                continue
            if abs(v) + w.depth * abs(vw) / vd > w.half:
                continue
        w.solved, w.offset, ok[k] = vel.copy(), (float(u), float(v)), True
    return ok
