"""crazyflow beside PyBullet: the `sim` setting, the one judge, batched trial sets.

The flights run crazyflow for real (in its child process); they are skipped only where the
`crazyflow` extra is not installed (CI installs it). The settings, the missing-extra message
and the geometric contacts need no crazyflow.
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from collision.parts import track_parts
from experiments.flight import crazyflow_flight as cf
from experiments.flight.settings import FlightSettings
from experiments.settings import RaceSettings, SweepSettings
from planners.errors import ConfigError
from planners.motion.settings import TrajectorySettings

needs_crazyflow = pytest.mark.skipif(
    not cf.available(),
    reason="the crazyflow extra is not installed (pip install 'gateplan[crazyflow]')",
)


# ---------------------------------------------------------------- settings, no crazyflow needed


def test_crazyflow_takes_the_peer_rates_unless_given():
    s = FlightSettings(sim="crazyflow")
    assert (s.ctrl_freq, s.pyb_freq) == (50, 500)
    assert FlightSettings().sim == "pybullet"
    assert (FlightSettings().ctrl_freq, FlightSettings().pyb_freq) == (48, 240)
    given = FlightSettings(sim="crazyflow", ctrl_freq=100, pyb_freq=1000)
    assert (given.ctrl_freq, given.pyb_freq) == (100, 1000)


def test_bad_sim_values_are_one_line_errors():
    with pytest.raises(ConfigError) as e:
        FlightSettings(sim="gazebo")
    assert len(e.value.lines) == 1 and "sim" in e.value.lines[0]
    assert RaceSettings(flight=FlightSettings(sim="crazyflow"), uncertainty="replan")
    for key, value in (("drag", False), ("ground_effect", True), ("gui", True), ("video", "a.gif")):
        with pytest.raises(ConfigError) as e:
            FlightSettings(sim="crazyflow", **{key: value})
        assert len(e.value.lines) == 1 and f"{key}: PyBullet's only" in e.value.lines[0], key
        assert FlightSettings(**{key: value}).sim == "pybullet"  # PyBullet flies them
    with pytest.raises(ConfigError):
        SweepSettings(tracks="t.toml", seeds=1, iterations=10, sim=["pybullet", "crazyflow"])
    with pytest.raises(ConfigError):
        SweepSettings(tracks="t.toml", seeds=1, iterations=10, fly=True, sim=["crazyflow"] * 2)


def test_sim_crazyflow_without_the_extra_is_one_line(monkeypatch, capsys, tmp_path):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "crazyflow" else real(name, *a),
    )
    monkeypatch.chdir(tmp_path)
    from experiments.cli import main

    assert main(["race", "--sim", "crazyflow"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "gateplan race: --sim crazyflow: crazyflow is not installed; "
        "pip install 'gateplan[crazyflow]'"
    ]
    assert not list(tmp_path.iterdir())  # refused before any work or folder


def test_a_sweep_over_crazyflow_without_the_extra_is_one_line(monkeypatch, tmp_path):
    from experiments.bench.config import read_config
    from experiments.tracks import default_track_path

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "crazyflow" else real(name, *a),
    )
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(
        f'[bench]\ntracks = ["{default_track_path()}"]\nseeds = 1\niterations = 100\n'
        'fly = true\nsim = ["pybullet", "crazyflow"]\n[[planners]]\nname = "biased-rrtstar"\n',
        encoding="utf-8",
    )
    with pytest.raises(ConfigError) as e:
        read_config(cfg)
    assert e.value.lines == [
        f"{cfg}: bench.sim: crazyflow is not installed; pip install 'gateplan[crazyflow]'"
    ]


def test_geometric_contacts_see_parts_and_the_ground_only_in_flight(track):
    pole = next(p for p in track_parts(track, inflated=False) if p.name.startswith("pole"))
    x, y = pole.xy
    away = np.array(track.arena.low, dtype=float) + [0.3, 0.3, 0.0]  # a corner: nothing near
    pos = np.array(
        [
            [x + pole.radius + 0.05, y, 0.5],  # the rim (0.06 m) reaches into the pole
            [x + pole.radius + 0.07, y, 0.5],  # clear of it
            [*away[:2], 0.005],  # on the ground, in flight
            [*away[:2], 0.005],  # on the ground, before takeoff ends
        ]
    )
    rot = np.repeat(np.eye(3)[None], len(pos), axis=0)
    times = np.array([3.0, 3.0, 3.0, 1.0])
    names = cf.touching(pos, rot, track, 2.0, 8.0, times)
    assert names == {0: {pole.name}, 2: {cf.GROUND}}


def test_the_geometric_contacts_agree_with_pybullets_on_a_flight_through_a_pole(track):
    """PyBullet flies into pole 1; our geometry, on the states it flew, touches the same pole
    within a control step of PyBullet's contact (and nothing else before it)."""
    from scipy.spatial.transform import Rotation

    from collision.world import World
    from experiments.flight import fly_trajectory
    from planners.motion.trajectory import fit_trajectory

    pole = next(p for p in track_parts(track, inflated=False) if p.name == "pole 1")
    x, y = pole.xy
    wp = np.array([track.takeoff_point, [x, y - 0.8, 0.7], [x, y + 0.7, 0.7]])
    empty = World.from_parts([], track.arena)
    traj = fit_trajectory(wp, [], empty, TrajectorySettings(v_max=1.0, a_max=2.0))
    quick = FlightSettings(takeoff_duration=1.5, hover_s=0.3, hold_s=0.3, land_duration=1.5)
    flown = fly_trajectory(traj, track, quick)
    hit = next(c for c in flown.collisions if c["body"] == "pole 1")
    st = flown.states
    rot = Rotation.from_euler("ZYX", st[["yaw", "pitch", "roll"]].to_numpy()).as_matrix()
    t = st.t.to_numpy()
    names = cf.touching(st[["x", "y", "z"]].to_numpy(), rot, track, 1.5, 1e9, t)
    first = min(names)
    assert names[first] == {"pole 1"}
    assert abs(t[first] - hit["time_s"]) <= 1.0 / quick.ctrl_freq + 1e-9


def test_contacts_are_events_when_touching_starts():
    times = np.arange(1, 8) * 0.1
    log = cf.contact_log(
        {1: {"pole 1"}, 2: {"pole 1"}, 4: {"pole 1"}, 5: {"pole 1", "ground"}}, times
    )
    assert log.events == [
        {"time_s": 0.2, "body": "pole 1"},
        {"time_s": 0.5, "body": "pole 1"},  # touched again after a free step
        {"time_s": 0.6, "body": "ground"},
    ]


@pytest.mark.parametrize("on", ["setpoint", "thrust"])
def test_crazyflow_draws_the_pybullet_flights_noise(on):
    """crazyflow's per-step draws are the PyBullet flight's (`fly._Disturbances`), number for
    number: the pushes of every physics step, the setpoint or thrust noise, on and off."""
    from collision.track import FlightConditions
    from experiments.flight.fly import _Disturbances

    cond = FlightConditions(
        action_noise=0.01,
        action_noise_on=on,
        force=((-0.1, -0.2, -0.3), (0.1, 0.2, 0.3)),
        torque=((0.0, 0.0, -0.01), (0.0, 0.0, 0.01)),
        disturb_every="physics",
        noise_seed=7,
    )

    class Recorder:  # stands in for the PyBullet Simulator's `disturb`
        def disturb(self, force, torque, thrust_noise, redraw=None):
            self.got = (force, torque, thrust_noise, redraw)

    sub, ref, sim = 10, _Disturbances(cond), Recorder()
    noise = cf.Noise(cond, sub)
    cmd = np.concatenate(
        [[0.1, 0.2, 0.3], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0, 0, 0, 1.0], [0] * 3]
    )
    for phase in ("off", "takeoff", "track", "track", "off", "land"):
        p, v, a, y = ref.step(sim, cmd[0:3], cmd[3:6], cmd[6:9], 0.0, on=phase != "off")
        out, force, torque, tnoise = noise.step(cmd, phase)
        f, t, tn, redraw = sim.got
        pushes = [redraw() for _ in range(sub)] if redraw else [(f, t)] * sub
        assert np.allclose(force, [q[0] for q in pushes]) and np.allclose(
            torque, [q[1] for q in pushes]
        )
        assert np.allclose(tnoise, tn if phase != "off" else 0.0)
        assert np.allclose(out[0:9], np.concatenate([p, v, a]))
        assert 2 * np.arctan2(out[11], out[12]) == pytest.approx(y)


# ---------------------------------------------------------------- flights in crazyflow


@pytest.fixture(scope="module")
def spline(track):
    from experiments.pipeline import race

    # from the takeoff point, as crazyflow flies by default (from the ground it loses the track)
    flight = FlightSettings(from_ground=False)
    return race(track, RaceSettings(flight=flight), until="trajectory").trajectory


@needs_crazyflow
def test_the_same_spline_passes_every_gate_in_both_simulators(track, spline, tmp_path, monkeypatch):
    from experiments.flight import fly_trajectory

    monkeypatch.chdir(tmp_path)

    flights = {
        "pybullet": fly_trajectory(spline, track),
        "crazyflow": cf.fly_trajectory_crazyflow(spline, track),
    }
    for sim, f in flights.items():
        assert f.gates_passed == list(track.order), (sim, f.failure)
        assert f.collisions == [], sim
        assert f.success, (sim, f.failure)
        assert f.to_dict()["settings"]["sim"] == sim
    c = flights["crazyflow"]
    assert (c.settings.ctrl_freq, c.settings.pyb_freq) == (50, 500)
    assert np.allclose(np.diff(c.states.t), 1 / 50)  # a state command every 20 ms
    assert c.states.z.iloc[0] == pytest.approx(track.start_pos[2])  # from rest on the ground
    # the laps are the same rules on different simulators: close, not equal
    assert abs(c.lap_time_s - flights["pybullet"].lap_time_s) < 0.5
    # lsy's clock, from the first control step on the ground: the takeoff and hover, then the lap
    s = c.settings
    assert c.race_time_s == pytest.approx(c.lap_time_s + s.takeoff_duration + s.hover_s, abs=0.03)
    assert not list(tmp_path.iterdir())  # nothing left in the user's folder (MuJoCo's log)


@needs_crazyflow
def test_a_batched_trial_set_equals_the_trials_one_by_one(track):
    from experiments.pipeline import race, race_trials

    settings = RaceSettings(flight=FlightSettings(sim="crazyflow"))
    batch = race_trials(track, settings, range(2))
    single = [race(track, settings.model_copy(update={"trial": k})) for k in range(2)]
    assert [r.true_track for r in batch] == [r.true_track for r in single]
    assert batch[0].true_track != batch[1].true_track  # the poles moved: two truths
    for b, s in zip(batch, single, strict=True):
        assert b.success == s.success
        assert b.flight.failure == s.flight.failure
        assert b.flight.gates_passed == s.flight.gates_passed
        if s.flight.lap_time_s is None:
            assert b.flight.lap_time_s is None
        else:
            assert abs(b.flight.lap_time_s - s.flight.lap_time_s) < 1e-3


# ---------------------------------------------------------------- the sweep axis and its table


def test_the_sim_axis_makes_one_run_per_simulator_of_the_same_plan(tmp_path):
    from experiments.bench.config import read_config
    from experiments.bench.spec import enumerate_runs
    from experiments.tracks import default_track_path

    cfg = tmp_path / "sweep.toml"
    cfg.write_text(
        "[bench]\n"
        f'tracks = ["{default_track_path()}"]\n'
        "seeds = 1\niterations = 100\nfly = true\n"
        'sim = ["pybullet", "crazyflow"]\n'
        '[[planners]]\nname = "biased-rrtstar"\n',
        encoding="utf-8",
    )
    runs = enumerate_runs(read_config(cfg))
    assert [r.run_id.rsplit("__", 1)[1] for r in runs] == ["pybullet", "crazyflow"]
    assert len({r.fingerprint() for r in runs}) == 2
    sims = [r.race.flight for r in runs]
    assert [(f.sim, f.ctrl_freq, f.pyb_freq) for f in sims] == [
        ("pybullet", 48, 240),
        ("crazyflow", 50, 500),
    ]
    assert sims[0].trajectory == sims[1].trajectory  # the same plan and trajectory limits


def test_the_simulators_table_pairs_the_same_plans():
    import pandas as pd

    from experiments.bench.report import sim_table

    rows = []
    for seed, (pb, cfy) in enumerate([((True, 6.8), (True, 7.0)), ((True, 6.9), (False, None))]):
        for sim, (ok, race) in (("pybullet", pb), ("crazyflow", cfy)):
            rows.append(
                {
                    "run_id": f"t__p__seed{seed}__{sim}",
                    "track": "t",
                    "label": "p",
                    "sim": sim,
                    "success": ok,
                    "race_time_s": race,
                    "lap_time_s": None if race is None else race - 2.5,
                }
            )
    table = sim_table(pd.DataFrame(rows)).set_index("sim")
    assert table.loc["pybullet", "success %"] == 100.0
    assert table.loc["crazyflow", "success %"] == 50.0
    assert table.loc["crazyflow", "success - pybullet (pts)"] == -50.0
    assert table.loc["crazyflow", "race - pybullet s (same plans)"] == pytest.approx(0.2)
    assert sim_table(pd.DataFrame(rows[:1])).empty  # one simulator: nothing to compare


# ---------------------------------------------------------------- drawn drones and replans


@needs_crazyflow
def test_drawn_conditions_fly_in_crazyflow_as_in_pybullet():
    """A true track's drawn drone flies in crazyflow as in PyBullet: the start pose (roll and
    pitch too), a heavier body the controller does not know (it hovers lower), a steady push
    (it drifts along it), setpoint noise drawn from the trial's seed (the same flight twice)."""
    from dataclasses import replace

    from collision.track import FlightConditions
    from experiments.tracks import load_track

    level0 = load_track("lsy-level0")
    fs = FlightSettings(sim="crazyflow", hover_s=0.6, land_duration=0.5, off_s=0.1)
    traj = _level0_traj(level0)
    conds = {
        "calm": FlightConditions(),
        "tilted": FlightConditions(start_roll=0.1, start_pitch=-0.2),
        "heavy": FlightConditions(mass_offset=0.01),
        "pushed": FlightConditions(force=((0.02, 0.0, 0.0), (0.02, 0.0, 0.0)), noise_seed=1),
        "noisy": FlightConditions(action_noise=0.01, noise_seed=3),
    }
    tracks = [replace(level0, conditions=c, start_yaw=0.3) for c in conds.values()]
    tracks.append(tracks[-1])  # the same trial again
    flown = cf.fly_batch([traj] * len(tracks), tracks, fs)
    flights = dict(zip([*conds, "again"], flown, strict=True))
    st = {k: f.states for k, f in flights.items()}
    first = st["tilted"].iloc[0]
    assert (first.roll, first.pitch, first.yaw) == pytest.approx((0.1, -0.2, 0.3), abs=1e-6)
    hover = st["calm"].phase == "hover"
    n = int(hover.sum())
    z = {k: s.z[hover.to_numpy()[: len(s)]].to_numpy()[:n] for k, s in st.items()}
    assert float(np.mean(z["calm"] - z["heavy"])) > 0.01  # 10 g more: it sags
    x = {k: s.x[hover.to_numpy()[: len(s)]].to_numpy()[:n] for k, s in st.items()}
    assert float(np.mean(x["pushed"] - x["calm"])) > 0.005
    assert not np.allclose(x["noisy"], x["calm"])
    assert np.array_equal(st["noisy"][["x", "y", "z"]], st["again"][["x", "y", "z"]])


def _level0_traj(level0):
    from collision.world import World
    from planners.motion.trajectory import build_trajectory
    from planners.race import plan_race

    nominal = level0.nominal()
    world = World.from_track(nominal)
    return build_trajectory(plan_race(nominal, world=world), world)


@needs_crazyflow
def test_replanning_worlds_advance_together_each_on_its_own():
    """lsy level 2 under `replan` in crazyflow: two trials flown together in one crazyflow
    child (a share of a trial set, `race_trials` flies its shares in processes) replan on what
    each sees of its own true track; trial 0 flown alone replans the same (same times,
    triggers and legs: a fixed latency makes the replans machine-free)."""
    from experiments.pipeline import _replan_share, race
    from experiments.tracks import load_track
    from experiments.trials import true_track

    level2 = load_track("lsy-level2")
    s = RaceSettings(uncertainty="replan", flight=FlightSettings(sim="crazyflow", latency=0.05))
    alone = race(level2, s.model_copy(update={"trial": 0}))
    truths = [true_track(level2, 0, k) for k in range(2)]
    together = _replan_share(level2, truths, s, alone.trajectory)

    def replans(f):
        return [(x.time_s, x.trigger, x.legs, x.latency_s) for x in f.replans]

    assert replans(together[0]) and replans(together[1])
    assert replans(together[0]) != replans(together[1])  # each its own truth
    assert replans(together[0]) == replans(alone.flight)
    assert together[0].failure == alone.flight.failure
    assert together[0].to_dict()["settings"]["sim"] == "crazyflow"
    assert "drag" not in together[0].to_dict()["settings"]  # PyBullet's only
