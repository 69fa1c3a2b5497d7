"""The race path from the ground: the takeoff made part of the trajectory.

lsy_drone_racing starts its clock with the drone at rest on the ground; a separate takeoff to
the plan's takeoff point (in the air, at the first gate's height) and a stop there cost seconds
of race time. `from_ground` turns a `RacePlan` into one whose path starts at the track's start
on the ground: a short vertical lift (so tracking errors near the ground do not touch it), then
straight on to the furthest point of the first leg that lift sees freely, and the rest of the
plan as it was. The spline and the racing line then start from rest there, like any path.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from collision.world import World

LIFT_M = 0.1  # m straight up from the start before the path turns towards the first gate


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


def from_ground(plan, world: World):
    """`plan` (a `RacePlan`) with its path started on the ground at the track's start."""
    start = np.asarray(plan.track.start_pos, dtype=float)
    waypoints, segments = ground_path(plan.waypoints, plan.gate_segments, start, world)
    if waypoints is plan.waypoints:
        return plan
    d = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    return replace(plan, waypoints=waypoints, gate_segments=segments, length=float(d.sum()))
