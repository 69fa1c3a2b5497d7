"""What a trial's draw changes in the PyBullet flight (issue 19): mass and inertia on the body,
the start pose, force and thrust disturbances; tilted gates in the world and the crossing test;
failures named by the first event in time; replans that move a blocked approach point; a fixed
replan latency that makes a (seed, trial) fly the same anywhere; `--min-success`."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from collision.gates import approach_points, gate_crossings, gate_parts
from collision.track import FlightConditions, PoseBounds
from collision.world import World
from experiments.cli import main as cli
from experiments.flight import fly_trajectory
from experiments.flight.fly import _first_failure
from experiments.flight.model import load_params
from experiments.flight.sensing import Replanner
from experiments.flight.settings import FlightSettings
from experiments.flight.sim import Simulator, p
from experiments.tracks import load_track
from experiments.trials import true_track
from planners.legs import race_legs
from planners.motion.trajectory import build_trajectory
from planners.race import plan_race
from planners.replan import free_approach, free_approaches
from planners.settings import PlanSettings

PEERS = Path(__file__).parent / "peer_files"


@pytest.fixture(scope="module")
def level0():
    return load_track("lsy-level0")


@pytest.fixture(scope="module")
def level0_traj(level0):
    nominal = level0.nominal()
    world = World.from_track(nominal)
    return build_trajectory(plan_race(nominal, world=world), world)


def test_drawn_mass_inertia_and_start_pose_are_set_on_the_body():
    track = load_track(str(PEERS / "lsy_level1.toml"))
    truth = true_track(track, 0, 4)
    c = truth.conditions
    params = load_params()
    sim = Simulator(truth, params, 240)
    try:
        mass, inertia = sim.body_dynamics()
        assert mass == pytest.approx(params.mass + c.mass_offset)
        assert inertia == pytest.approx(np.asarray(params.inertia) + c.inertia_offset)
        pos, quat = p.getBasePositionAndOrientation(sim.drone, physicsClientId=sim.client)
        roll, pitch, yaw = p.getEulerFromQuaternion(quat)
        assert pos == pytest.approx(truth.start_pos)
        assert (roll, pitch, yaw) == pytest.approx(
            (c.start_roll, c.start_pitch, truth.start_yaw), abs=1e-6
        )
        assert truth.start_pos != track.start_pos and c.start_roll != 0.0
    finally:
        sim.close()


def test_force_and_thrust_noise_are_applied_in_the_simulator(level0, level0_traj):
    # a hover phase (off by default since races time from the ground) to watch the push in
    fs = FlightSettings(hover_s=0.5, land_duration=0.5, off_s=0.1)
    calm = fly_trajectory(level0_traj, level0, fs)
    push = FlightConditions(force=((0.02, 0.0, 0.0), (0.02, 0.0, 0.0)), noise_seed=1)
    pushed = fly_trajectory(level0_traj, replace(level0, conditions=push), fs)
    noisy = FlightConditions(action_noise=0.002, action_noise_on="thrust", noise_seed=1)
    shaken = fly_trajectory(level0_traj, replace(level0, conditions=noisy), fs)
    a, b, c = (r.states[["x", "y", "z"]].to_numpy() for r in (calm, pushed, shaken))
    n = min(len(a), len(b), len(c))
    hover = calm.states.phase[:n] == "hover"
    # a steady 0.02 N push along +x moves the hovering drone along +x
    assert float(np.mean(b[:n][hover, 0] - a[:n][hover, 0])) > 0.002
    assert float(np.max(np.abs(c[:n] - a[:n]))) > 1e-4
    again = fly_trajectory(level0_traj, replace(level0, conditions=noisy), fs)
    assert np.array_equal(again.states[["x", "y", "z"]].to_numpy(), c)  # seeded per trial


def test_a_tilted_gate_is_tilted_in_the_world_and_in_its_crossing_test():
    track = load_track("lsy-level0")
    g = track.gates[3]  # yaw 0: flown along +x
    tilted = replace(g, pitch=0.5)
    c = np.asarray(g.center)
    line = np.array([c + [-0.5, 0.0, 0.18], c + [0.5, 0.0, 0.18]])  # 2 cm inside the opening
    assert gate_crossings(line, g) and not gate_crossings(line, tilted)
    top = [q for q in gate_parts(tilted) if q.name.endswith("top bar")][0]
    assert top.axes[2] == pytest.approx([math.sin(0.5), 0.0, math.cos(0.5)])
    before, after = approach_points(tilted, 0.3)
    assert (after - before)[2] == pytest.approx(-0.6 * math.sin(0.5))  # the normal tilts too


def test_first_failure_in_time_names_the_failure():
    text, all_ = _first_failure(
        [(10.68, "left the arena at t=10.68 s"), (4.8, "collided with gate 2 top bar at t=4.80 s")]
    )
    assert text.startswith("collided with gate 2 top bar at t=4.80 s (then: left the arena")
    assert all_ == ("collided with gate 2 top bar at t=4.80 s", "left the arena at t=10.68 s")


def test_a_pole_hit_before_a_gate_is_missed_is_the_cause(level0, level0_traj):
    """Issue 19: "missed gate 2" was reported where pole 2 was hit first."""
    t_hit = level0_traj.gate_times[0] + 0.3  # past gate 1, on the way to gate 2
    pos = level0_traj.states(t_hit)[0][0]
    poles = list(level0.obstacles)
    poles[1] = replace(poles[1], pos=(float(pos[0]), float(pos[1])), radius=0.2)
    truth = replace(level0, obstacles=tuple(poles))
    result = fly_trajectory(level0_traj, truth, FlightSettings())
    assert not result.success
    assert result.failure.startswith("collided with pole 2"), result.failure
    assert result.failures[0].startswith("collided with pole 2")
    assert any(f.startswith("missed gate") for f in result.failures[1:]), result.failures
    times = [float(f.split("t=")[1].split(" ")[0]) for f in result.failures if "t=" in f]
    assert times == sorted(times)
    from experiments.trials import failure_cause

    assert failure_cause(result.failure) == "collided with pole 2"


def test_a_blocked_approach_point_is_moved_off_the_pole(level0):
    """Issue 19 (lsy level 2, trial 10): a seen pole 5 cm from an unseen gate's nominal
    approach point failed the replan in milliseconds; now the approach point moves."""
    legs = race_legs(level0)
    entry = np.asarray(legs[2].goal)  # gate 3's entry
    poles = list(level0.obstacles)
    poles[2] = replace(poles[2], pos=(float(entry[0]) + 0.05, float(entry[1])))
    known = replace(level0, obstacles=tuple(poles))
    world = World.from_track(known.nominal())
    assert world.point_collides(entry)
    q = free_approach(known.gate(3), entry, np.asarray(legs[3].start), world)
    assert q is not None and not world.point_collides(q)
    assert not world.segments_collide(q[None], np.asarray(legs[3].start)[None])[0]
    moved = free_approaches(known, legs, 0, world)
    assert np.array_equal(moved[2].goal, q) and np.array_equal(moved[0].goal, legs[0].goal)


def test_replan_flies_past_a_pole_beside_an_approach_point(level0, level0_traj, monkeypatch):
    legs = race_legs(level0)
    entry = np.asarray(legs[2].goal)
    poles = list(level0.obstacles)
    poles[2] = replace(poles[2], pos=(float(entry[0]) + 0.05, float(entry[1])))
    truth = replace(level0, obstacles=tuple(poles))
    fs = FlightSettings(latency=0.05)

    def flight():
        rp = Replanner(level0, truth, PlanSettings(), fs.trajectory, fs.ctrl_freq, fs.latency)
        return fly_trajectory(level0_traj, truth, fs, replanner=rp)

    result = flight()
    assert not any(r.failure for r in result.replans), [r.failure for r in result.replans]
    assert result.success, result.failure
    import experiments.flight.sensing as sensing

    monkeypatch.setattr(sensing, "free_approaches", lambda known, legs, first, world: legs)
    without = flight()  # without the search the replan gives up, as issue 19 saw
    assert not without.success and without.failure.startswith("replan: ")


def test_fixed_latency_flies_the_same_and_says_so(tmp_path):
    outs = []
    for name in ("a", "b"):
        out = tmp_path / name
        cli(
            ["race", "lsy-level2", "--uncertainty", "replan", "--trial", "1", "--latency", "0.05"]
            + ["--no-plots", "--out", str(out)]
        )
        outs.append(json.loads((out / "flight.json").read_text()))
    a, b = outs
    assert a["replans"] and a["settings"]["latency"] == 0.05
    for r in a["replans"]:
        assert r["latency_s"] == 0.05 and r["latency"] == "fixed" and r["measured_s"] > 0
        assert r["wait_s"] == pytest.approx(math.ceil(0.05 * 48) / 48)
    strip = ("measured_s",)
    assert [{k: v for k, v in r.items() if k not in strip} for r in a["replans"]] == [
        {k: v for k, v in r.items() if k not in strip} for r in b["replans"]
    ]
    assert a["gate_times_s"] == b["gate_times_s"] and a["failure"] == b["failure"]


def test_min_success_exits_5_with_one_line(tmp_path, capsys):
    code = cli(
        ["race", "lsy-level2", "--uncertainty", "nominal", "--trials", "3"]
        + ["--min-success", "0.7", "--out", str(tmp_path / "mc")]
    )
    err = capsys.readouterr().err
    assert code == 5  # seed 0's trial 2 flown blind hits gate 3: 2/3 is below 70 %
    lines = [x for x in err.splitlines() if "--min-success" in x]
    assert len(lines) == 1 and "below --min-success 70 %" in lines[0]
    assert cli(["race", "--trials", "1", "--min-success", "2"]) == 2
    assert "--min-success" in capsys.readouterr().err


def test_latency_flag_and_config_key_are_checked(tmp_path, capsys):
    assert cli(["race", "--latency", "-1"]) == 2
    assert "--latency" in capsys.readouterr().err
    cfg = tmp_path / "c.toml"
    cfg.write_text("[flight]\nlatency = 0.04\n")
    from experiments.settings import read_run_config

    assert read_run_config(str(cfg)).flight.latency == 0.04
    cfg.write_text('[flight]\nlatency = "slow"\n')
    assert cli(["race", "--config", str(cfg)]) == 2
    assert "flight.latency" in capsys.readouterr().err


def test_start_bounds_stay_valid_when_unused():
    assert PoseBounds().exact and not PoseBounds.symmetric(roll=0.1).exact


def test_below_min_success_names_the_worst_trial_set():
    import pandas as pd

    from experiments.trials import below_min_success

    runs = pd.DataFrame(
        {
            "track": ["a"] * 4 + ["b"] * 2,
            "label": ["p"] * 6,
            "uncertainty": ["replan"] * 6,
            "trial": [0, 1, 2, 3, 0, 1],
            "success": [True, True, True, False, True, False],
        }
    )
    assert below_min_success(runs, 0.5) == ""
    line = below_min_success(runs, 0.6)
    assert line.startswith("success 1/2 = 50.0 % (b, p, replan) is below min_success 60 %")
    assert below_min_success(runs.assign(trial=None), 0.99) == ""  # no trials: no trial set


def test_bench_min_success_exits_5(tmp_path, capsys):
    cfg = tmp_path / "sweep.toml"
    track = Path(__file__).resolve().parents[2] / "experiments/tracks/lsy-level2.toml"
    cfg.write_text(
        f"[bench]\ntracks = [{str(track)!r}]\nseeds = 1\niterations = 100\nfly = true\n"
        'trials = 1\nuncertainty = "nominal"\nmin_success = 1.0\n'
        '[[planners]]\nname = "biased-rrtstar"\n'
    )
    code = cli(["bench", str(cfg), "--out", str(tmp_path / "out"), "--workers", "1"])
    err = capsys.readouterr().err
    assert code == 5, err
    assert len([x for x in err.splitlines() if "below min_success 100 %" in x]) == 1
    cfg.write_text(cfg.read_text().replace("min_success = 1.0", "min_success = 1.5"))
    assert cli(["bench", str(cfg), "--out", str(tmp_path / "out2")]) == 2
    assert "bench.min_success" in capsys.readouterr().err


def test_lsy_force_is_drawn_every_physics_step_scg_every_control_step(level0, level0_traj):
    """lsy's simulator inserts its dynamics disturbance before every integration step;
    safe-control-gym draws one per control step."""
    lsy = load_track(str(PEERS / "lsy_level1.toml"))
    scg = load_track(str(PEERS / "scg_level3.yaml"))
    assert lsy.uncertainty.vehicle.disturb_every == "physics"
    assert scg.uncertainty.vehicle.disturb_every == "control"
    fs = FlightSettings(land_duration=0.5, off_s=0.1)
    forces = []

    class Spy(Simulator):
        def step(self, rpm, state):
            forces.append(self.force.copy())
            super().step(rpm, state)

    import experiments.flight.fly as fly

    for every in ("physics", "control"):
        forces.clear()
        cond = FlightConditions(
            force=((-0.01,) * 3, (0.01,) * 3), disturb_every=every, noise_seed=2
        )
        original = fly.Simulator
        fly.Simulator = Spy
        try:
            fly_trajectory(level0_traj, replace(level0, conditions=cond), fs)
        finally:
            fly.Simulator = original
        sub = fs.pyb_freq // fs.ctrl_freq
        block = np.array(forces[sub * 10 : sub * 11])  # one control step, in flight
        distinct = len({tuple(f) for f in block})
        assert distinct == (sub if every == "physics" else 1), every


def test_a_shrunk_replan_world_keeps_the_nominal_inflation():
    """The replan world is nominal: when its margin shrinks (a point already inside it) it
    must not grow by the pose bounds' cover (lsy level 2 trial 17: every point collided)."""
    from experiments.flight.sensing import replan_world

    known = load_track("lsy-level2")
    pole = known.obstacles[1]
    near = np.array([pole.pos[0] + pole.radius + 0.08, pole.pos[1], 1.0])  # inside 0.1 m
    world = replan_world(known, near[None])
    real = {q.name: q for q in gate_parts(known.gates[0])}
    for q in world.parts:
        if q.name in real and isinstance(q, type(real[q.name])) and hasattr(q, "half"):
            grow = q.half[0] - real[q.name].half[0]
            assert 0.05 - 1e-9 <= grow < 0.1, (q.name, grow)
    assert not world.point_collides(np.asarray(race_legs(known)[0].goal))
