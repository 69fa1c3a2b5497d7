"""PyBullet flights: the default track flown by each main planner, and detection that is real.

Forced trajectories (through a pole, past a gate, over a gate) are fitted against an empty world
so the trajectory verifier lets them through; the flight must then report what happened.
"""

from __future__ import annotations

import numpy as np
import pytest

from collision.gates import gates_passed
from collision.parts import track_parts
from collision.world import World
from experiments.flight import flight_to_dict, fly_plan, fly_trajectory
from experiments.flight.model import Mixer, load_params
from experiments.flight.settings import FlightSettings
from experiments.tracks import load_track, shipped_tracks
from planners.errors import InputError
from planners.legs import approach_points
from planners.motion.settings import TrajectorySettings
from planners.motion.trajectory import fit_trajectory
from planners.problem import Budget
from planners.race import plan_race

MAIN_PLANNERS = ["biased-rrtstar", "ompl-rrtstar", "ompl-rrtconnect", "ompl-informedrrtstar"]
STATE_COLUMNS = [
    "t",
    "x",
    "y",
    "z",
    "vx",
    "vy",
    "vz",
    "roll",
    "pitch",
    "yaw",
    "ref_x",
    "ref_y",
    "ref_z",
]
JSON_KEYS = {
    "success",
    "gates_passed",
    "order",
    "collisions",
    "lap_time_s",
    "flight_time_s",
    "planned_duration_s",
    "max_tracking_error_m",
    "mean_tracking_error_m",
    "min_clearance_m",
}
# short hover phases keep the forced flights quick; the schedule is still takeoff/track/land
QUICK = FlightSettings(takeoff_duration=1.5, hover_s=0.3, hold_s=0.3, land_duration=1.5)


@pytest.fixture(scope="module")
def empty(track):
    return World.from_parts([], track.arena)


@pytest.mark.parametrize("planner", MAIN_PLANNERS)
def test_default_track_flies_with_success(track, world, planner):
    plan = plan_race(track, planner, seed=0, budget=Budget(iterations=500), world=world)
    assert plan.solved, plan.failure
    result = fly_plan(plan, world, FlightSettings())
    assert result.success, result.failure
    assert result.gates_passed == list(track.order)
    assert result.collisions == [] and result.landed and not result.left_arena
    assert result.lap_time_s is not None and 0 < result.lap_time_s < 12.0
    assert result.max_tracking_error_m < 0.1
    # lsy's clock: the line starts on the ground, no separate takeoff before it
    assert result.states.phase.iloc[0] == "track"
    assert result.race_time_s == pytest.approx(result.lap_time_s)
    d = flight_to_dict(result)
    assert JSON_KEYS <= set(d)
    assert list(result.states.columns[:1]) == ["t"]
    assert set(STATE_COLUMNS) <= set(result.states.columns)
    # one row per control step
    steps = np.diff(result.states.t.to_numpy())
    assert np.allclose(steps, 1.0 / FlightSettings().ctrl_freq)


def _through(track, gate_ids, extra=None):
    """A hand-made race path: takeoff point, then the approach points of `gate_ids`."""
    pts = [track.takeoff_point]
    segs = []
    for gid in gate_ids:
        pts.extend(np.asarray(p, float) for p in (extra or {}).get(gid, []))
        before, after = approach_points(track.gate(gid))
        segs.append((len(pts), len(pts) + 1))
        pts.extend([before, after])
    return np.array(pts), segs


def test_a_trajectory_through_a_pole_collides_with_that_pole(track, empty):
    pole = next(p for p in track_parts(track, inflated=False) if p.name == "pole 1")
    x, y = pole.xy  # pole 1 stands at (1.5, -2.5), 1.05 m tall
    start = track.takeoff_point
    wp = np.array([start, [x, y - 0.8, 0.7], [x, y + 0.7, 0.7]])
    traj = fit_trajectory(wp, [], empty, TrajectorySettings(v_max=1.0, a_max=2.0))
    result = fly_trajectory(traj, track, QUICK)
    assert not result.success
    bodies = [c["body"] for c in result.collisions]
    assert "pole 1" in bodies
    hit = next(c for c in result.collisions if c["body"] == "pole 1")
    assert hit["time_s"] > QUICK.takeoff_duration
    assert "pole 1" in result.failure or "missed gate" in result.failure


def test_a_trajectory_that_skips_a_gate_misses_it(track):
    wp, segs = _through(track, [1, 3, 4], extra={3: [(1.1, -1.2, 1.0)]})
    # free with the safety margin (the poles' +-0.2 m cover would close the detour)
    world = World.from_track(track.nominal())
    assert not world.segments_collide(wp[:-1], wp[1:]).any()
    traj = fit_trajectory(
        wp, segs, world, TrajectorySettings(v_max=2.0, a_max=4.0), gate_ids=[1, 3, 4]
    )
    result = fly_trajectory(traj, track, QUICK)
    assert result.gates_passed == [1]
    assert not result.success
    assert "missed gate 2" in result.failure
    assert result.lap_time_s is None


def test_a_crossing_outside_the_opening_does_not_count(track, empty):
    g = track.gate(1)
    c, n = np.asarray(g.center), g.normal
    over = c + np.array([0.0, 0.0, 0.45])  # above the top bar (opening top 1.2, bar top 1.25)
    wp = np.array([track.takeoff_point, over - 0.6 * n, over + 0.6 * n])
    traj = fit_trajectory(wp, [], empty, TrajectorySettings(v_max=1.0, a_max=2.0))
    result = fly_trajectory(traj, track, QUICK)
    flown = result.states[["x", "y", "z"]].to_numpy()
    local = (flown - c) @ g.frame.T
    assert local[:, 1].min() < 0 < local[:, 1].max()  # it did cross the gate's plane
    assert gates_passed(flown, track) == [] and result.gates_passed == []
    assert result.collisions == []  # above the frame, clear of it
    assert not result.success and "missed gate 1" in result.failure


def test_leaving_the_arena_is_reported(track, empty):
    lo = track.arena.low
    wp = np.array([track.takeoff_point, [lo[0] + 0.3, -3.0, 1.0]])
    traj = fit_trajectory(wp, [], empty, TrajectorySettings(v_max=1.0, a_max=2.0))
    # shift the arena so the end of the flight is outside it
    from dataclasses import replace

    from collision.track import Arena

    small = replace(track, arena=Arena((lo[0] + 0.6, lo[1], lo[2]), track.arena.high))
    result = fly_trajectory(traj, small, QUICK)
    assert result.left_arena and not result.success
    assert "left the arena" in result.failure


def test_mixer_inverts_and_clips():
    params = load_params()
    mixer = Mixer(params)
    rpm, sat = mixer.rotor_rpm(params.weight, np.zeros(3))
    assert not sat and np.allclose(rpm, params.hover_rpm)
    thrust = params.kf * rpm**2
    assert np.allclose(params.mixer @ thrust, [params.weight, 0, 0, 0])
    rpm, sat = mixer.rotor_rpm(2 * params.max_thrust, np.zeros(3))
    assert sat and np.allclose(rpm, params.max_rpm)
    assert params.mass == 0.027 and params.arm == 0.0397 and params.thrust2weight == 2.25
    assert np.allclose(params.inertia, [1.4e-5, 1.4e-5, 2.17e-5])


def test_bad_settings_are_user_errors():
    for kw in (
        {"pyb_freq": 100},
        {"ctrl_freq": 7},
        {"pyb_freq": 500, "ctrl_freq": 48},
        {"video": "flight.avi"},
    ):
        with pytest.raises(InputError):
            FlightSettings(**kw).check()


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_video_is_written_headless(track, empty, tmp_path, suffix):
    wp = np.array([track.takeoff_point, track.takeoff_point + [0.5, 0, 0]])
    traj = fit_trajectory(wp, [], empty, TrajectorySettings(v_max=1.0, a_max=2.0))
    out = tmp_path / f"flight{suffix}"
    # 95 x 71: odd sizes, which H.264 (yuv420p) cannot take as they are
    s = FlightSettings(
        takeoff_duration=0.5,
        hover_s=0.1,
        hold_s=0.1,
        land_duration=0.5,
        off_s=0.1,
        video=str(out),
        video_fps=5,
        video_width=95,
        video_height=71,
    )
    fly_trajectory(traj, track, s)
    assert out.stat().st_size > 0
    import imageio.v2 as imageio

    with imageio.get_reader(out) as reader:  # decode it back (Pillow for GIF, ffmpeg for MP4)
        frames = [f for f in reader]  # noqa: C416 (the ffmpeg reader's len() is inf)
    assert len(frames) >= 5
    h, w = frames[0].shape[:2]
    assert (w, h) == ((95, 71) if suffix == ".gif" else (96, 72))
    assert np.ptp(np.asarray(frames[len(frames) // 2], dtype=float)) > 0  # not a blank frame


def test_same_inputs_fly_the_same(track, empty):
    wp = np.array([track.takeoff_point, track.takeoff_point + [0.8, 0.3, 0.0]])
    traj = fit_trajectory(wp, [], empty, TrajectorySettings(v_max=1.5, a_max=3.0))
    s = FlightSettings(takeoff_duration=0.8, hover_s=0.1, hold_s=0.1, land_duration=0.8)
    a, b = fly_trajectory(traj, track, s), fly_trajectory(traj, track, s)
    assert a.states.equals(b.states)
    assert flight_to_dict(a) == flight_to_dict(b)


def test_schedule_mirrors_the_course_commands(track, empty):
    from experiments.flight.schedule import Schedule

    wp = np.array([track.takeoff_point, track.takeoff_point + [1.0, 0.0, 0.0]])
    traj = fit_trajectory(wp, [], empty, TrajectorySettings(v_max=1.0, a_max=2.0))
    start = np.asarray(track.start_pos, dtype=float)
    sched = Schedule(
        start,
        traj,
        takeoff_duration=2.0,
        hover=0.5,
        hold=0.5,
        land_height=0.03,
        land_duration=2.0,
        off=0.5,
    )
    assert [p.name for p in sched.phases] == ["takeoff", "hover", "track", "hold", "land", "off"]
    name, (pos, vel, _, _) = sched.reference(0.0)
    assert name == "takeoff" and np.allclose(pos, start) and np.allclose(vel, 0)
    name, (pos, vel, _, _) = sched.reference(2.0)
    assert name == "hover" and np.allclose(pos, traj.start) and np.allclose(vel, 0)
    t_track = sched.phase("track").start
    name, (pos, _, _, _) = sched.reference(t_track + 0.5 * traj.duration)
    assert name == "track" and np.allclose(pos, traj.evaluate(0.5 * traj.duration).pos)
    name, (pos, _, _, _) = sched.reference(sched.phase("land").end - 1e-9)
    assert name == "land" and pos[2] == pytest.approx(0.03, abs=1e-6)


def test_a_ground_start_has_no_takeoff_and_joins_the_drones_start(track, empty):
    from experiments.flight.schedule import GROUND_JOIN_S, Schedule

    start = np.asarray(track.start_pos, dtype=float)
    wp = np.array([start, start + [0.0, 0.0, 0.5], start + [1.0, 0.0, 0.5]])
    traj = fit_trajectory(wp, [], empty, TrajectorySettings(v_max=1.0, a_max=2.0))
    drone = start + [0.05, -0.03, 0.01]  # a true start pose beside the nominal one
    sched = Schedule.from_settings(drone, traj, FlightSettings())
    assert sched.phase("takeoff").duration == 0 and sched.phase("track").start == 0
    name, (pos, vel, _, _) = sched.reference(0.0)
    assert name == "track" and np.allclose(pos, drone) and np.allclose(vel, 0)
    name, (pos, _, _, _) = sched.reference(GROUND_JOIN_S + 0.1)
    assert np.allclose(pos, traj.evaluate(GROUND_JOIN_S + 0.1).pos)
    t = np.linspace(0.0, GROUND_JOIN_S, 200)
    p = np.array([sched.reference(x)[1][0] for x in t])
    assert np.abs(np.diff(p, axis=0)).max() < 0.01  # continuous: the offset fades out
    # a trajectory starting in the air keeps its takeoff
    high = fit_trajectory(wp[1:], [], empty, TrajectorySettings(v_max=1.0, a_max=2.0))
    assert Schedule.from_settings(drone, high, FlightSettings()).phase("takeoff").duration > 0


@pytest.mark.parametrize("path", shipped_tracks(), ids=lambda p: p.rsplit("/", 1)[-1])
def test_every_shipped_track_flies_at_the_default_limits(path):
    from experiments.tracks.validate import planned_track

    tr = planned_track(load_track(path))  # lsy level 2: its gates close under inflation
    w = World.from_track(tr)
    plan = plan_race(tr, "ompl-rrtconnect", seed=0, budget=Budget(iterations=2000), world=w)
    assert plan.solved, plan.failure
    result = fly_plan(plan, w)
    assert result.success, result.failure
    assert result.gates_passed == list(tr.order)
