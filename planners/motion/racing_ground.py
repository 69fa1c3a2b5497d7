"""The race path on lsy's clock: from the ground, and on past the last gate.

lsy_drone_racing starts its clock with the drone at rest on the ground and stops it at the last
gate; a separate takeoff to the plan's takeoff point (in the air, at the first gate's height)
costs seconds, and a path that stops at the last gate's exit point (the approach distance past
it) makes the drone brake before the last gate. `ground_path` turns a race path into one whose
path starts at the track's start on the ground: a short vertical lift (so tracking errors near
the ground do not touch it), then straight on to the furthest point of the first leg that lift
sees freely, and the rest of the path as it was. `run_out` goes on past the last gate along its
direction, as far as is free (with a free way down to land), so the last gate is crossed at
speed and the braking comes after it. The spline and the racing line then start from rest on
the ground and stop beyond the last gate, like any path.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from collision.world import World

LIFT_M = 0.1  # m straight up from the start before the path turns towards the first gate
RUN_OUT_M = (1.5, 1.2, 0.9, 0.6, 0.3)  # m past the last gate's exit point tried, longest first
LAND_Z = 0.05  # m: the run-out's end needs a free way down to this height


def ground_path(
    waypoints: np.ndarray, gate_segments, start: np.ndarray, world: World
) -> tuple[np.ndarray, tuple[tuple[int, int], ...]]:
    """(waypoints, gate_segments) from `start` on the ground: start, a lift `LIFT_M` above it,
    then the first-leg point furthest along that the lift reaches by a free straight line
    (at worst the takeoff point, straight above), and the path's rest."""
    w = np.asarray(waypoints, dtype=float)
    start = np.asarray(start, dtype=float)
    lift = start + np.array([0.0, 0.0, LIFT_M])
    if len(w) == 0 or np.allclose(w[0], start):
        return w, tuple(gate_segments)
    if lift[2] >= w[0][2] or world.segments_collide(start[None], lift[None])[0]:
        lift = None  # the takeoff point is lower than the lift: climb straight to it
    first_gate = gate_segments[0][0] if gate_segments else len(w) - 1
    j = 0
    if lift is not None:
        for k in range(first_gate, 0, -1):  # the furthest first-leg point the lift sees
            if not world.segments_collide(lift[None], w[k][None])[0]:
                j = k
                break
    head = [start] if lift is None else [start, lift]
    path = np.vstack([np.array(head), w[j:]])
    shift = len(head) - j
    return path, tuple((a + shift, b + shift) for a, b in gate_segments)


def run_out(
    waypoints: np.ndarray, gate_segments, world: World
) -> tuple[np.ndarray, tuple[tuple[int, int], ...]]:
    """`waypoints` with a straight run-out added past the last gate when the path ends at its
    exit point (no goal leg follows): the longest of `RUN_OUT_M` along the gate's direction
    that is free, with a free way down to `LAND_Z`; unchanged when none is."""
    w = np.asarray(waypoints, dtype=float)
    segments = tuple(gate_segments)
    if not segments or segments[-1][1] != len(w) - 1:
        return w, segments
    entry, exit_ = w[segments[-1][0]], w[segments[-1][1]]
    axis = exit_ - entry
    norm = float(np.linalg.norm(axis))
    if norm == 0:
        return w, segments
    axis = axis / norm
    for length in RUN_OUT_M:
        end = exit_ + length * axis
        down = np.array([end[0], end[1], LAND_Z])
        hit = world.segments_collide(np.array([exit_, end]), np.array([end, down]))
        if not hit.any():
            return np.vstack([w, end]), segments
    return w, segments


def lsy_path(waypoints, gate_segments, start, world: World, ground: bool, finish: bool):
    """The path as `from_ground` and `run_out` make it (each when asked)."""
    if ground:
        waypoints, gate_segments = ground_path(waypoints, gate_segments, start, world)
    if finish:
        waypoints, gate_segments = run_out(waypoints, gate_segments, world)
    return waypoints, tuple(gate_segments)


def lsy_plan(plan, world: World, ground: bool = True, finish: bool = True):
    """`plan` (a `RacePlan`) with its path started on the ground at the track's start
    (`ground`) and run out past the last gate (`finish`)."""
    start = np.asarray(plan.track.start_pos, dtype=float)
    waypoints, segments = lsy_path(plan.waypoints, plan.gate_segments, start, world, ground, finish)
    if len(waypoints) == len(plan.waypoints) and np.array_equal(waypoints, plan.waypoints):
        return plan
    d = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    return replace(plan, waypoints=waypoints, gate_segments=segments, length=float(d.sum()))
