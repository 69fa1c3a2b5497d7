"""The time-optimal scaling stays near time-optimal on real plans, and within v_max and a_max.

Regression for a collapse: a leg that leaves a gate and turns straight back (the planner's next
waypoint a few cm behind the exit) is fitted with a near-cusp whose curvature peak fell between
the 1 cm samples; the interpolated trajectory spiked to ~2000 m/s^2 there and the limit was then
lowered along the whole path (low-loop with ompl-informedrrtstar, seed 1: a 250 s trajectory for
a 27 m path at 4 m/s). The plans below each reproduced it (or a smaller global slow-down) before
the fix; all are fixed iteration budgets, so deterministic.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from collision.world import World
from experiments.tracks import load_track, shipped_tracks
from planners.motion.settings import TrajectorySettings
from planners.motion.timescale import optimal_speed, sample_curve, times_from_speed
from planners.motion.trajectory import fit_trajectory
from planners.problem import Budget
from planners.race import plan_race

V_MAX, A_MAX = TrajectorySettings().v_max, TrajectorySettings().a_max
TRACKS = {p.rsplit("/", 1)[-1].split(".")[0]: p for p in shipped_tracks()}
# (track, planner, seed, iterations per leg): before the fix the trajectory took
CASES = [
    ("low-loop", "ompl-informedrrtstar", 1, 2000),  # 250 s (the reported 146 s lap)
    ("low-loop", "ompl-bitstar", 1, 1000),  # 76 s
    ("lsy-level0-native", "biased-rrtstar", 1, 1000),  # 94 s
    ("lsy-level0-native", "ompl-informedrrtstar", 2, 1000),  # 39 s
    ("aer1217", "ompl-rrtconnect", 0, 1000),  # 6.9 s (limit lowered everywhere by 1-6 %)
    ("forest", "biased-rrtstar", 1, 1000),  # 17.0 s
]


@cache
def _track_world(name: str):
    track = load_track(TRACKS[name])
    return track, World.from_track(track)


def rest_to_rest_bound(length: float, v_max: float, a_max: float) -> float:
    """No trajectory of this length from rest to rest under v_max and a_max is faster."""
    if length > v_max**2 / a_max:
        return length / v_max + v_max / a_max
    return 2.0 * math.sqrt(length / a_max)


def check_limits_and_optimality(traj, v_max: float, a_max: float) -> None:
    # measured on the trajectory itself, every 0.5 ms
    t = np.arange(0.0, traj.duration, 5e-4)
    _, vel, acc = traj.states(t)
    assert np.linalg.norm(vel, axis=1).max() <= v_max * (1 + 1e-3)
    assert np.linalg.norm(acc, axis=1).max() <= a_max * (1 + 2e-3)
    assert np.allclose(traj.states(0.0)[1], 0) and np.allclose(traj.states(traj.duration)[1], 0)
    lower = rest_to_rest_bound(traj.length, v_max, a_max)
    assert lower <= traj.duration <= 3.0 * lower
    # nowhere much slower than the discretised profile under the unlowered limits
    samples = sample_curve(traj.curve)
    ideal = times_from_speed(samples.s, optimal_speed(samples, v_max, a_max))[-1]
    assert traj.duration <= 1.02 * ideal


@pytest.mark.parametrize(
    "name, planner, seed, iterations", CASES, ids=[f"{c[0]}-{c[1]}-s{c[2]}" for c in CASES]
)
def test_time_optimal_duration_is_sane_on_real_plans(name, planner, seed, iterations):
    track, world = _track_world(name)
    plan = plan_race(track, planner, seed=seed, budget=Budget(iterations=iterations), world=world)
    assert plan.solved, plan.failure
    traj = fit_trajectory(
        plan.waypoints,
        plan.gate_segments,
        world,
        TrajectorySettings(v_max=V_MAX, a_max=A_MAX),
        gate_ids=tuple(track.order),
    )
    check_limits_and_optimality(traj, V_MAX, A_MAX)


def _u_turn_after_a_gate():
    """Out of a gate along +x, then straight back: the next waypoint 8 cm behind the exit."""
    return np.array(
        [
            [1.2, 1.5, 0.8],
            [1.8, 1.5, 0.8],
            [1.717, 1.505, 0.794],
            [1.258, 1.564, 0.776],
            [0.91, 1.621, 0.764],
            [0.452, 1.698, 0.738],
        ]
    )


@pytest.mark.parametrize("v_max, a_max", [(2.0, 4.0), (4.0, 8.0), (8.0, 18.0)])
def test_a_near_cusp_after_a_gate_is_slowed_locally(v_max, a_max):
    empty = World.from_parts([], _track_world("aer1217")[0].arena)
    traj = fit_trajectory(
        _u_turn_after_a_gate(), [(0, 1)], empty, TrajectorySettings(v_max=v_max, a_max=a_max)
    )
    u = np.linspace(0.0, traj.curve.length_u, 200001)
    d1, d2 = traj.curve(u, 1), traj.curve(u, 2)
    kappa = np.linalg.norm(np.cross(d1, d2), axis=1) / np.linalg.norm(d1, axis=1) ** 3
    assert kappa.max() > 1e4  # the curve does turn back on a radius below 0.1 mm
    check_limits_and_optimality(traj, v_max, a_max)
    # it crawls through the cusp only: the turn-around costs well under a second
    assert traj.duration < rest_to_rest_bound(traj.length, v_max, a_max) + 1.0
