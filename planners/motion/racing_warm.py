"""A re-solve in flight started from the line being flown (`planners.replan` → `racing_rest`).

Cold, a re-solve searches every waypoint's whole grid of velocities (all speeds, the whole
cone) for `grid_rounds` rounds: on lsy level 2 that search was two thirds of a re-solve's CPU
and the re-solve missed the replan's 50 ms wait. The line being flown already crosses the
same gates and windows, most of them where they still are: each waypoint of the re-solve
starts its grid round the velocity the flown line has where it passes nearest (in route order:
level 2 flies back through gate 3's opening, the same place twice), narrowed as after a
repair (`racing_line._grid_range`), with fewer rounds (`SEEDED_ROUNDS`). A waypoint the flown
line passes no nearer than `SEED_REACH` (a gate seen far from its nominal pose) keeps its
whole grid. The line is verified and repaired as any other: only the search's start changes.
Deterministic: the flown line is a function of the flight, not of the machine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.motion.racing_types import METHOD

SEEDED_ROUNDS = 4  # search rounds of a seeded re-solve (cold: grid_rounds)
# a seeded solve slower than the flown line's rest by more than this share is searched cold
# too, and the faster kept (measured on lsy level 2: a seed trapped by a gate seen moved)
SEED_SLACK = 0.05
SEED_REACH = 0.3  # m: a waypoint farther than this from the flown line is searched cold
SEED_STEP_S = 0.01  # s between the flown line's samples
# m/s: slower than this the flown line's direction says nothing (the apex of a U-turn, where
# it stops): such a waypoint is searched cold
SEED_SPEED = 0.3


@dataclass(frozen=True)
class FlownLine:
    """Samples of the racing line flown from the re-solve's start on (its time 0)."""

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
    racing line (the spline, a blend): nothing to start from."""
    piece = _piece_at(traj, t0)
    if piece is None or getattr(piece, "method", "") != METHOD:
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


def seed_waypoints(waypoints: list, flown: FlownLine, fixed_kinds: tuple[int, ...]) -> int:
    """Set each free waypoint's `solved` (the velocity its grid starts round) to the flown
    line's where it passes nearest, in order; those farther than `SEED_REACH`, or where it is
    slower than `SEED_SPEED`, are left to the cold search. Returns how many were seeded."""
    free = [k for k, w in enumerate(waypoints) if w.kind not in fixed_kinds]
    if not free or len(flown.t) == 0:
        return 0
    points = np.array([waypoints[k].pos for k in free], dtype=float)
    idx, dist = nearest_in_order(points, flown.pos)
    seeded = 0
    for k, i, gap in zip(free, idx, dist, strict=True):
        if gap <= SEED_REACH and float(np.linalg.norm(flown.vel[i])) >= SEED_SPEED:
            waypoints[k].solved = flown.vel[i].copy()
            seeded += 1
    return seeded
