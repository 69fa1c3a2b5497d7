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
    with pytest.raises(ConfigError) as e:
        RaceSettings(flight=FlightSettings(sim="crazyflow"), uncertainty="replan")
    assert "pybullet only" in e.value.lines[0]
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


def test_body_rates_of_a_level_turn():
    """A level circle at speed v, radius R, heading along the velocity: the body turns at v/R
    about world z, so its rates are (0, -w sin(tilt), w cos(tilt)) with the thrust tilted
    inward by atan(v^2 / R / g)."""
    v, r, n = 2.0, 1.5, 200
    w = v / r
    t = np.linspace(0, 2, n)
    acc = np.stack([-r * w * w * np.cos(w * t), -r * w * w * np.sin(w * t), 0 * t], 1)
    jerk = np.stack([r * w**3 * np.sin(w * t), -r * w**3 * np.cos(w * t), 0 * t], 1)
    rates = cf.body_rates(acc, jerk, w * t + np.pi / 2, np.full(n, w))
    tilt = np.arctan2(r * w * w, 9.81)
    assert np.allclose(rates, [0.0, -w * np.sin(tilt), w * np.cos(tilt)], atol=1e-9)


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
