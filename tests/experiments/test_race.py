"""`gateplan race` and `gateplan fly` through the CLI: files, keys, exit codes, user errors."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from experiments.cli import main
from experiments.tracks import default_track_path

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
FLIGHT_KEYS = {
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


def test_race_end_to_end_writes_its_folder(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["race", "--out", str(out), "--iterations", "500"]) == 0
    captured = capsys.readouterr()
    assert "aer1217-course" in captured.out and "success          yes" in captured.out
    # the stage lines go to stderr as each stage ends
    assert "  plan " in captured.err and "  flight " in captured.err
    for name in ("plan.json", "flight.json", "states.csv", "top.png", "3d.png", "speed_error.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    plan = json.loads((out / "plan.json").read_text())
    assert plan["planner"] == "biased-rrtstar" and len(plan["waypoints"]) >= 2
    flight = json.loads((out / "flight.json").read_text())
    assert FLIGHT_KEYS <= set(flight)
    assert flight["success"] is True and flight["gates_passed"] == flight["order"]
    assert flight["lap_time_s"] < 12.0
    states = pd.read_csv(out / "states.csv")
    assert set(STATE_COLUMNS) <= set(states.columns) and len(states) > 100
    assert not (out / "speed_by_method.png").exists()  # the spline alone: nothing to compare


def test_race_with_the_racing_line_plots_speed_by_method(tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        main(
            ["race", "--out", str(out), "--iterations", "500", "--trajectory", "time-optimal"]
            # from the hover point: from the ground the compiled line falls back on aer1217
            # today (issue 20: the line's repairs), and there is nothing to compare then
            + ["--hover", "0.1"]
        )
        == 0
    )
    assert "racing line" in capsys.readouterr().err
    png = out / "speed_by_method.png"
    assert png.is_file() and png.stat().st_size > 0


def test_fly_writes_json_and_states(tmp_path):
    js, csv = tmp_path / "f.json", tmp_path / "s.csv"
    code = main(
        [
            "fly",
            default_track_path(),
            "--planner",
            "ompl-rrtconnect",
            "--seed",
            "1",
            "--json",
            str(js),
            "--states",
            str(csv),
            "--v-max",
            "2.5",
            "--a-max",
            "5",
        ]
    )
    assert code == 0
    d = json.loads(js.read_text())
    assert FLIGHT_KEYS <= set(d) and d["success"] and d["collisions"] == []
    assert d["trajectory"]["v_max"] == 2.5 and d["trajectory"]["a_max"] == 5
    header = csv.read_text().splitlines()[0].split(",")
    assert header[0] == "t" and set(STATE_COLUMNS) <= set(header)


def test_failed_flight_exits_4(tmp_path):
    js = tmp_path / "f.json"
    # the seed's fixed gain at 6 m/s ignores the corners: the drone cannot follow
    code = main(
        [
            "fly",
            default_track_path(),
            "--planner",
            "ompl-rrtconnect",
            "--scaling",
            "gain",
            "--gain",
            "6",
            "--json",
            str(js),
        ]
    )
    assert code == 4
    d = json.loads(js.read_text())
    assert d["success"] is False and d["failure"]


def test_unsolved_plan_exits_3(capsys):
    code = main(["fly", default_track_path(), "--planner", "ompl-rrtstar", "--iterations", "1"])
    assert code == 3
    assert "planning failed" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["fly", "no-such-track.toml"], "no-such-track.toml"),
        (["fly", default_track_path(), "--v-max", "-1"], "--v-max"),
        (["fly", default_track_path(), "--planner", "warp-drive"], "warp-drive"),
        (["fly", default_track_path(), "--pyb-freq", "500"], "multiple of ctrl_freq"),
        (["race", "--video", "x.avi"], ".avi"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


def test_config_file_keys_are_checked(tmp_path, capsys):
    cfg = tmp_path / "run.toml"
    cfg.write_text('[planner]\nname = "ompl-rrtconnect"\n[flight]\nv_max = 2.0\nwarp = 9\n')
    assert main(["fly", default_track_path(), "--config", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert str(cfg) in err and "flight.warp" in err


def test_config_file_sets_planner_and_limits(tmp_path):
    cfg = tmp_path / "run.toml"
    cfg.write_text(
        '[planner]\nname = "ompl-rrtconnect"\n[plan]\nseed = 2\n'
        "[flight]\nv_max = 1.5\na_max = 3.0\n"
    )
    js = tmp_path / "f.json"
    assert main(["fly", default_track_path(), "--config", str(cfg), "--json", str(js)]) == 0
    d = json.loads(js.read_text())
    assert d["trajectory"]["v_max"] == 1.5 and d["trajectory"]["a_max"] == 3.0
