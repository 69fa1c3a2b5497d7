"""Trajectory: spacing, straight gate segments, end velocities, limits, optimality, verification."""

from __future__ import annotations

import numpy as np
import pytest

from collision.gates import gates_passed
from collision.parts import track_parts
from collision.world import World
from experiments.tracks import default_track_path, load_track
from planners.motion.settings import TrajectorySettings
from planners.motion.spline import densify, drop_collinear, split_pieces
from planners.motion.trajectory import TrajectoryError, build_trajectory, fit_trajectory
from planners.problem import Budget
from planners.race import plan_race


@pytest.fixture(scope="module")
def plan(track, world):
    return plan_race(track, "biased-rrtstar", seed=3, budget=Budget(iterations=600), world=world)


@pytest.fixture(scope="module")
def traj(plan, world):
    return build_trajectory(plan, world, TrajectorySettings(v_max=2.0, a_max=4.0))


def dense(traj, n=20001):
    t = np.linspace(0.0, traj.duration, n)
    return (t, *traj.states(t))


def test_densify_keeps_points_and_bounds_spacing():
    pts = np.array([[0, 0, 1], [1.0, 0, 1], [1.0, 0.05, 1], [3.0, 2.0, 1.5]])
    out = densify(pts, 0.3)
    gaps = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert gaps.max() <= 0.3 + 1e-12
    for p in pts:
        assert np.min(np.linalg.norm(out - p, axis=1)) < 1e-12
    # per-segment spacing refines one stretch only
    out2 = densify(pts, [0.3, 0.3, 0.05])
    assert len(out2) > len(out)
    assert np.linalg.norm(np.diff(out2[-5:], axis=0), axis=1).max() <= 0.05 + 1e-12


def test_collinear_points_are_dropped_and_corners_kept():
    line = np.array([[0, 0, 1.0], [0.5, 0, 1], [1, 0, 1], [1, 1, 1], [1, 1.5, 1], [1, 2, 1]])
    assert np.allclose(drop_collinear(line), [[0, 0, 1], [1, 0, 1], [1, 2, 1]])


def test_knots_are_within_max_spacing(plan, traj):
    for (a, b), piece in zip(traj.curve.spans, traj.curve.pieces, strict=True):
        if piece.kind == "leg":
            inside = (traj.curve.knots >= a - 1e-9) & (traj.curve.knots <= b + 1e-9)
            pts = traj.curve(traj.curve.knots[inside])
            assert np.linalg.norm(np.diff(pts, axis=0), axis=1).max() <= 0.3 + 1e-9
    # the curve interpolates every corner of the race path
    for p in plan.waypoints:
        assert np.min(np.linalg.norm(traj.curve.knot_points - p, axis=1)) < 1e-9


def test_rest_to_rest_and_limits(traj):
    t, pos, vel, acc = dense(traj)
    assert np.allclose(vel[0], 0) and np.allclose(vel[-1], 0)
    assert np.allclose(pos[0], traj.start) and np.allclose(pos[-1], traj.end)
    speed = np.linalg.norm(vel, axis=1)
    assert speed.max() <= 2.0 * (1 + 1e-3)
    assert speed.max() > 1.9  # and it does use the speed it may
    assert np.linalg.norm(acc, axis=1).max() <= 4.0 * 1.01


def test_velocity_continuous_at_the_joins(traj):
    for a, _ in traj.curve.spans[1:]:
        left, right = traj.curve(a - 1e-9, 1), traj.curve(a + 1e-9, 1)
        assert np.linalg.norm(left - right) < 1e-6


def test_gate_segments_are_straight_along_the_normal(track, traj):
    t, pos, vel, _ = dense(traj)
    u = traj.time_map(t)
    gates = [p for p in traj.curve.pieces if p.kind == "gate"]
    assert len(gates) == len(track.order)
    for (a, b), piece in zip(traj.curve.spans, traj.curve.pieces, strict=True):
        if piece.kind != "gate":
            continue
        gate = track.gate(int(piece.label.split()[1]))
        inside = (u > a + 1e-6) & (u < b - 1e-6)
        local = (pos[inside] - np.asarray(gate.center)) @ gate.frame.T
        assert np.abs(local[:, 0]).max() < 1e-9 and np.abs(local[:, 2]).max() < 1e-9
        direction = vel[inside] / np.linalg.norm(vel[inside], axis=1, keepdims=True)
        assert np.abs(np.abs(direction @ gate.normal) - 1).max() < 1e-9
    assert gates_passed(pos, track) == list(track.order)


def test_verified_free_and_clearance_reported(world, traj):
    t, pos, _, _ = dense(traj)
    assert not world.segments_collide(pos[:-1], pos[1:]).any()
    assert 0.0 <= traj.min_clearance_m <= 0.1 + 1e-9  # the gate openings leave 0.1 m
    assert traj.nearest_part


def test_straight_line_is_bang_coast_bang():
    """Time-optimal on a line of length L: L/v + v/a when L > v²/a."""
    empty = World.from_parts([], load_track(default_track_path()).arena)
    wp = np.array([[-2.0, 0, 1], [2.0, 0, 1]])
    tr = fit_trajectory(wp, [], empty, TrajectorySettings(v_max=2.0, a_max=4.0))
    assert tr.duration == pytest.approx(4.0 / 2.0 + 2.0 / 4.0, rel=2e-3)
    tr_short = fit_trajectory(
        np.array([[0, 0, 1.0], [0.5, 0, 1]]), [], empty, TrajectorySettings(v_max=2, a_max=4)
    )
    assert tr_short.duration == pytest.approx(2 * np.sqrt(0.5 / 4.0), rel=2e-3)  # triangle


def test_cornering_slows_to_the_centripetal_limit():
    empty = World.from_parts([], load_track(default_track_path()).arena)
    theta = np.linspace(0, 1.5 * np.pi, 200)
    r = 0.5
    wp = np.stack([r * np.cos(theta), r * np.sin(theta), np.ones_like(theta)], axis=1)
    tr = fit_trajectory(wp, [], empty, TrajectorySettings(v_max=5.0, a_max=2.0, max_spacing=0.05))
    t = np.linspace(0, tr.duration, 4001)
    speed = np.linalg.norm(tr.states(t)[1], axis=1)
    assert speed.max() <= np.sqrt(2.0 * r) * 1.02


def test_gain_scaling_is_the_seed_rule(plan, world, traj):
    tr = build_trajectory(plan, world, TrajectorySettings(scaling="gain", gain=1.0))
    assert tr.duration == pytest.approx(tr.length / 1.0, rel=1e-9)
    _, _, vel, _ = dense(tr)
    assert np.allclose(vel[0], 0) and np.allclose(vel[-1], 0)
    assert tr.length == pytest.approx(traj.length)
    # the optimal profile at v_max = gain is never slower than the fixed gain
    fast = build_trajectory(plan, world, TrajectorySettings(v_max=1.0, a_max=4.0))
    assert fast.duration <= tr.duration + 1.0
    assert fast.duration >= tr.length / 1.0


def test_evaluate_is_a_full_state_setpoint(traj):
    sp = traj.evaluate(0.5 * traj.duration)
    assert sp.pos.shape == sp.vel.shape == sp.acc.shape == (3,)
    assert isinstance(sp.yaw, float)
    before, after = traj.evaluate(-1.0), traj.evaluate(traj.duration + 1.0)
    assert np.allclose(before.pos, traj.start) and np.allclose(after.pos, traj.end)


def test_deterministic(plan, world, traj):
    again = build_trajectory(plan, world, TrajectorySettings(v_max=2.0, a_max=4.0))
    assert again.duration == traj.duration
    assert np.array_equal(again.curve.knot_points, traj.curve.knot_points)


def _corner_path(track, off=0.37):
    """Round gate 1's right bar closely: in at 45 degrees, 2 cm along its outer face, out again.

    The inflated bar spans u in [0.1, 0.35] and n in [-0.125, 0.125] about the centre. The
    polyline is free, but a spline through these four knots alone keeps the 45-degree tangent
    at the corners and bows inward across the face, into the bar.
    """
    g = track.gate(1)
    c, u, n = np.asarray(g.center), g.u, g.normal
    wp = np.array(
        [c - 0.6 * n + 0.8 * u, c - 0.2 * n + off * u, c + 0.2 * n + off * u, c + 0.6 * n + 0.8 * u]
    )
    return wp, []


def test_verification_catches_a_spline_cutting_a_gate_corner(track, world):
    wp, segs = _corner_path(track)
    assert not world.segments_collide(wp[:-1], wp[1:]).any()  # the polyline is free
    with pytest.raises(TrajectoryError) as err:
        fit_trajectory(wp, segs, world, TrajectorySettings(max_spacing=10.0), repair=False)
    assert "gate 1 right bar" in str(err.value)
    fixed = fit_trajectory(wp, segs, world, TrajectorySettings(max_spacing=10.0))
    assert fixed.refinements > 0
    t = np.linspace(0, fixed.duration, 5001)
    pos = fixed.states(t)[0]
    assert not world.segments_collide(pos[:-1], pos[1:]).any()


def test_a_grazing_leg_is_flown_along_its_polyline_stopping_at_corners(track, world):
    """1 micrometre from the bar: no spline through 1 cm knots stays out; the polyline does."""
    wp, segs = _corner_path(track, off=0.35 + 1e-6)
    assert not world.segments_collide(wp[:-1], wp[1:]).any()
    tr = fit_trajectory(wp, segs, world, TrajectorySettings(v_max=2.0, a_max=4.0))
    assert tr.polyline_legs == ("leg 1",)
    t = np.linspace(0, tr.duration, 20001)
    pos, vel, acc = tr.states(t)
    assert not world.segments_collide(pos[:-1], pos[1:]).any()
    assert 0 <= tr.min_clearance_m < 1e-5
    for corner in wp[1:3]:  # it stops at each corner, and turns there
        i = np.argmin(np.linalg.norm(pos - corner, axis=1))
        assert np.linalg.norm(pos[i] - corner) < 1e-3 and np.linalg.norm(vel[i]) < 0.01
    assert np.linalg.norm(acc, axis=1).max() <= 4.0 * 1.01


def test_a_path_through_a_pole_cannot_be_made_free(track, world):
    pole = [p for p in track_parts(track) if p.name == "pole 2"][0]
    x, y = pole.xy
    wp = np.array([[x - 0.6, y, 0.8], [x + 0.6, y, 0.8]])
    with pytest.raises(TrajectoryError) as err:
        fit_trajectory(wp, [], world)
    assert "pole 2" in str(err.value)  # its exit code: tests/experiments/test_cli_plan.py


def test_bad_limits_are_input_errors_naming_the_key(world):
    from planners.errors import ConfigError

    wp = np.array([[0, 0, 1.0], [1, 0, 1]])
    for kw in ({"v_max": 0}, {"a_max": -1}, {"scaling": "fast"}, {"v_max": float("nan")}):
        with pytest.raises(ConfigError) as err:
            fit_trajectory(wp, [], world, TrajectorySettings(**kw))
        assert len(err.value.lines) == 1 and next(iter(kw)) in err.value.lines[0]


def test_pieces_follow_the_gate_segments(plan):
    pieces = split_pieces(plan.waypoints, plan.gate_segments, plan.track.order)
    assert [p.label for p in pieces if p.kind == "gate"] == [f"gate {g}" for g in plan.track.order]
    kinds = [p.kind for p in pieces]
    assert kinds[0] == "leg" and "gate" in kinds


def test_the_jerk_limit_setting_reaches_the_racing_line():
    from tests.planners.test_racing_line import A_MAX, OPTIONS, V_MAX, pole_track

    track = pole_track()
    world = World.from_track(track)
    plan = plan_race(track, "biased-rrtstar", seed=1, budget=Budget(iterations=400), world=world)
    lines = {}
    for jerk in (None, 30.0):
        limits = TrajectorySettings(v_max=V_MAX, a_max=A_MAX, method="time-optimal", jerk_max=jerk)
        lines[jerk] = build_trajectory(plan, world, limits, racing=OPTIONS, fallback=False)
    assert lines[None].info["jerk_max"] == 10 * A_MAX  # the line's default
    assert lines[30.0].info["jerk_max"] == 30.0
    assert lines[30.0].lap_duration > lines[None].lap_duration  # a tighter limit is slower
